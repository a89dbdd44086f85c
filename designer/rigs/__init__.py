"""The rig kinds a spec's [rig] may name (their fields and defaults), their sensors, and the arm's M, C, G."""
