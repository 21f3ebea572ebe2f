"""Helipad detectors behind one protocol."""
