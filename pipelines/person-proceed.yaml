# People with the default detector (as `person`), and seed 001's Proceed as a debounced
# event: `proceed` turns true once someone has been seen in 3 frames running and false once
# nobody has been seen for 1 s, so one missed or spurious detection does not flip it.
version: 1
name: person-proceed
description: People (default model) with a debounced `proceed` event (on after 3 frames, off after 1 s).
stages:
  - dnn_detect:
      profile: ssdlite-person
      classes: [person]
      confidence: 0.3
      nms_iou: 0.45
      proceed: true
  - events:
      rules:
        - {event: flag, name: proceed, label: person, for_frames: 3, clear_for_s: 1.0}
