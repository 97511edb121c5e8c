"""Pictures: cameras, renderers, figures and the class palette."""
