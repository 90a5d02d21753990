"""The arm: loading a URDF or a known arm (:mod:`.loading`, :mod:`.urdf`), the
:class:`~pinadapt.model.robot.Robot` and its dynamics, the unknown parameters and their
regressors (:mod:`.parameters`), physical consistency (:mod:`.physical`). It imports nothing of
the rest of pinadapt but its errors and input checks."""
