"""Scores: the paper's protocol per (frame, object) pair and per object (metrics), and paired
bootstrap intervals over frames (stats)."""
