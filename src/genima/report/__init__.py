"""Reading evaluation folders into the paper's tables and figures: run discovery (:mod:`.results`), the
scaling axis (:mod:`.scaling`), tables (:mod:`.tables`), charts (:mod:`.plots`) and the pages
(:mod:`.page`, ``genima report``). Evaluations themselves run in :mod:`genima.evaluate`."""
