"""Helpers shared by the tests (not tests themselves): comparisons, float purity, sanitizers, bags."""
