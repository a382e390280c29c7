"""Files written by mjbench: atomic writes, logs, figures, clips."""
