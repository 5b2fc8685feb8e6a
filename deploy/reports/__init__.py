"""A run's report, by the deployment's ``[report] kind``: the report plugins
(:mod:`.plugin`), the paper's gait report (:mod:`.paper`), the foraging report
(:mod:`.forage`, with :mod:`.forage_measures`), and reading traces (:mod:`.analysis`)."""
