"""What benchmark experiments share, so a script under ``bench/`` is a thin entry point: the
paper's demonstration mix (:mod:`.demos`), labeled drives turned into training parts
(:mod:`.parts`), a run's results document saved after every step (:mod:`.results`), the
machine it ran on (:mod:`.machine`) and report helpers (:mod:`.report`). A rollout with
interventions is :func:`backseat.sim.rollout.rollout`."""
