"""Analyses of the Drake systems (installed as ``eptest_drake.analysis``; imports only the core and
``eptest_drake.systems``, never the app layer).  One module per job:

Detector dynamics (paper "Equations of motion", "Numerical cases"):

- :mod:`.linearize`: Drake AutoDiff linearisation of the detector plant in minimal coordinates, in W and in the
  spinning frame;
- :mod:`.modes`: natural frequencies, mode shapes and shape-derived labels at rest and at spin; the
  attachment-geometry search;
- :mod:`.precession`: rigid-body precession (formula, linearisations, a rigid-body simulation);
- :mod:`.lines`: spectral lines as integer combinations of f_s, λ and the elastic modes;
- :mod:`.commensurability`: distances of every line to f_s and 2 f_s in resolution bins, exact relations;
- :mod:`.linear_analysis`: all of the above in one call (what ``eptest-drake modes`` reports).

Free fall (paper "Detector Dynamics", Figures 10-12):

- :mod:`.fall`: run the full Diagram into a :class:`~.fall.FallRecord` with Drake's SimulatorConfig;
- :mod:`.accelerometer`: the accelerometer response from the linearisation;
- :mod:`.ep_estimate`: the EP template, the least-squares estimator and its noise Monte Carlo;
- :mod:`.fall_checks`: torque-free invariants and step-halving convergence;
- :mod:`.simulate`: the four above under one import path;
- :mod:`.spectra`: windowed amplitude spectra, peaks, least-squares line fits, lock-in;
- :mod:`.fall_analysis`: spectrum, labelled peaks and EP estimate of a record (what ``eptest-drake simulate``
  reports).

Requirements (paper "Conclusions"):

- :mod:`.budget`: the error budget at f_s;
- :mod:`.sweeps` (package): release-tolerance sweeps and scans on Dask;
- :mod:`.campaign`, :mod:`.campaign_stats`, :mod:`.attitude_knowledge`: a campaign of noisy falls on the sweeps'
  engine, its combined estimate, η at 95 % against N, and the EP template from an estimated attitude.

The commands that write these results are in the app layer (``eptest_drake.app.commands``).
"""
