"""The application layer: the command line, one thin module per command, the report, the golden check, the
benchmarks and the figure style.  It imports every layer below it (core, systems, analysis); nothing imports it."""
