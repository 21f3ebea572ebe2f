"""Policies: anything that maps an observation to the four discrete branches."""
