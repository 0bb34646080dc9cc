"""Pictures: overlays and error images (overlay), a frame's inputs and features and the
likelihood tables as figures (show), the evaluation as one HTML page (report)."""
