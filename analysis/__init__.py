"""Analyses of the Drake systems (imported as ``eptest_drake.analysis``).

Detector dynamics (issue 3): :mod:`.linearize` (Drake AutoDiff linearisation, minimal and spinning-frame
coordinates), :mod:`.modes` (natural frequencies, shapes, labels; attachment-geometry search),
:mod:`.precession`, :mod:`.commensurability`, :mod:`.modes_command` (``eptest-drake modes``).
"""
