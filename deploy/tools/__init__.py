"""Tools on a run: MCAP recording and replay (:mod:`.recording`, :mod:`.replay`), the
live service table of ``dacs top`` (:mod:`.top`) and the 3D viewer (:mod:`.viewer`)."""
