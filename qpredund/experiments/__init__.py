"""The experiments: every method on a scenario, the constraint scenes, their rows, tables and figures.

They stand on the simulation (:mod:`qpredund.simulation`) and below the command line, which prints
and writes what they return:

* :mod:`.compare`: the six runs of ``qpredund compare`` (the paper's methods and the QP), the
  ``--sweep`` over reference magnitudes, their tables;
* :mod:`.scenes`: constraint scenes, Eq. (21) against the QP with limits and with collision
  rows, and issue 11's "Done when" (``qpredund scenes``);
* :mod:`.rows`: the row of one run, the ``compare --json`` contract; :mod:`.table`: the text
  tables;
* :mod:`.figures`: the paper's Figs. 2-7 and the plots of one run; :mod:`.scene_figures`: a
  constraint scene's sweep and margins.
"""
