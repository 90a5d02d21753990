"""What runs on the arm: the laws (:mod:`.laws`), the adaptation rules (:mod:`.adaptation`), the
projection onto the bounded, physically consistent set (:mod:`.projection`), the defaults
derived from the arm (:mod:`.defaults`), gains and smoothing, the factory
(:func:`~pinadapt.control.factory.make_controller`) and the paper's preset. It imports the arm
model and nothing of simulation, studies, identification or the faces."""
