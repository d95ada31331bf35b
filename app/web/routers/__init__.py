"""One router per resource: health, the current run, the stored runs, the body, selection."""
