"""The command-line shell over the library: parsing, progress, exit codes only."""
