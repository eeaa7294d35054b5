"""The paper's symbols and the env's limits, the input checks, the branch-free ops, the paper's
scenario and the missing-extra error: what every other part of lanekeep_env builds on."""
