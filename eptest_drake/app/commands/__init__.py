"""One thin module per ``eptest-drake`` command: run the analysis, write its files, return its JSON."""
