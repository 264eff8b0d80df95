# Pick `cpu` or `gpu` by the device found (said at start-up). Fields set here win over the preset.
name: auto
