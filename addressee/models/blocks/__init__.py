"""The parts a composed network is built from: face encoders, pose encoders, merges, temporal parts, heads."""
