"""The web viewer's files (HTML, JS, CSS), shipped as package data; no code."""
