"""What benchmark experiments share, so a script under ``bench/`` is an entry point over the
core: the paper's demonstration mix (:mod:`.demos`), labeled drives turned into training parts
(:mod:`.parts`), one model trained and recorded as the workers train it (:mod:`.training`),
tested on held-out tracks with its failures located (:mod:`.evaluation`), a run's results
document saved after every step with its report (:mod:`.results`), the machine it ran on
(:mod:`.machine`) and report helpers (:mod:`.report`). A rollout with interventions is
:func:`backseat.sim.rollout.rollout`."""
