"""Metrics over landings and the tables, in the paper's form, that report them."""
