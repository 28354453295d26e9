"""Runs of the paper's protocol, stored as folders of plain files."""
