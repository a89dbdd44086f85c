"""The CasADi plant models, their registry by rig kind, and the sensors' models."""
