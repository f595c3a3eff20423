"""Reports: typed result records, the evidence derived from them, the claims table, figures and markdown."""
