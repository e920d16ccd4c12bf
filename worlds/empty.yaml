# yaml-language-server: $schema=../schema/world.schema.json
# Nothing but a floor at z = 0.
name: empty
description: A floor plane at z = 0 and a light
floor: true
