"""Studies of trained runs and their reports: tuning, recipes, resilience, JaxMARL's peers,
results summaries (``results/summary``) and the pages ``make docs`` generates from them."""
