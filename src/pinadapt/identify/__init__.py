"""Identification of the arm from a log: reading logs (:mod:`.logs`), an excitation trajectory
(:mod:`.excitation`), least squares and physically consistent identification
(:mod:`.identification`)."""
