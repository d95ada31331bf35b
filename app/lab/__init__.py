"""The lab service: the one thing the UIs (web API, Viser viewer) talk to."""
