"""Analyses of the Drake systems (imported as ``eptest_drake.analysis``).

Detector dynamics (issue 3): :mod:`.linearize` (Drake AutoDiff linearisation, minimal and spinning-frame
coordinates), :mod:`.modes` (natural frequencies, shapes, labels; attachment-geometry search),
:mod:`.precession`, :mod:`.commensurability`, :mod:`.modes_command` (``eptest-drake modes``).

Free fall (issue 4): :mod:`.simulate` (run the full Diagram, EP template and estimate, accelerometer response,
torque-free invariants), :mod:`.spectra` (windowed amplitude spectra, peaks, least-squares line fits, lock-in),
:mod:`.simulate_command` (``eptest-drake simulate`` / ``bench simulate``: Figures 10-12).
"""
