"""The tuner: the families and bounds it searches, the search and its report."""
