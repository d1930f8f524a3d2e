"""The filament model: forces, switch, scenes, presets and the hydrodynamic models
(docs/model.md)."""
