"""What the scripts share: tables and progress on the terminal, output files written whole,
and the benchmark harness."""
