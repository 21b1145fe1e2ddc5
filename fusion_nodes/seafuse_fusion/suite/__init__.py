"""The whole suite: demo, end-to-end evaluation of recorded node outputs, visual report."""
