"""Jobs: units of work run on Ray or in process, and training runs as units."""
