"""Node-tree builders (volume materials) and render-quality scene presets."""
