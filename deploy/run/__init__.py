"""Running a deployment: its file (:mod:`.deployment`, :mod:`.hosts`), the supervisor
that starts every service as its own process on a Zenoh router (:mod:`.supervisor`,
:mod:`.launch`), and the same run in one process (:mod:`.inproc`)."""
