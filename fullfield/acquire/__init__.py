"""Run one impact test: config -> devices -> trigger -> record -> session file."""
