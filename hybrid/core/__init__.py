"""Run one scene: the case, the scene it builds, the run loop, its results folder and the
fluid references it couples (docs/architecture.md)."""
