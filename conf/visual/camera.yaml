# visual=camera: the visual input as the iCub's own eye sees the objects (countgrid/robot/camera.py).
# A table and one object per chosen location, the object's centre at that location's pointing target
# (conf/robot/icub.yaml `targets`), rendered headless by PyBullet's TinyRenderer from the right eye of
# iKin's iCubEye chain (conf/robot/icub.yaml `eye`). The map: the object mask (the render's
# segmentation: pixels where an object is seen) pooled into each location's image region (a pixel goes
# to the location whose projection is nearest along the line's image), L1-normalised as
# the ideal map is (docs/model.md#sequences-and-targets). Each location's object is rendered alone once (at each jitter position); a
# scene's map is the sum of its objects', checked at start-up against real renders of random full scenes
# (the largest difference is logged and recorded in run.json). `python -m countgrid.robot` draws a scene.
source: camera           # ideal: the paper's saliency map (visual=ideal) | camera: the map from the iCub's eye
scene:
  shape: sphere          # sphere | box | cylinder
  size: 0.006            # m: the radius (sphere; cylinder, 2 x size tall) or half the side (box); the 20
                         # locations are 0.0158 m apart, so objects stay apart below 0.0079 m with no jitter
  colour: [0.85, 0.15, 0.15]   # the objects' RGB, 0..1
  table: [0.55, 0.55, 0.55]    # the table's RGB
  jitter: 0.0            # m: each object stands at one of jitter_steps x jitter_steps positions within
                         # +/- jitter of its location (along and across the line), chosen at random per
                         # object and scene (0: exactly at the location)
  jitter_steps: 3        # positions per axis within +/- jitter (jitter_steps x jitter_steps in all); each is
                         # rendered once per location, so render time grows with its square
camera:
  eye: right             # right | left (iCubEye "right" / "left", kinematic version 1)
  neck: [-15.0, 0.0, 0.0]  # neck pitch, roll, yaw in degrees (negative pitch: looking down); the eyes'
                         # tilt and pan are then turned to fixate the centre of the line, within limits
                         # (here tilt -24.5, pan -7.1). The line is 0.3 m wide about 0.3 m from the eye: with
                         # the head bent further (pitch -25 or below), the whole line no longer fits the image
  width: 320             # px: the image's width, as iCub_SIM's cameras give it (robotology/icub-main
                         # app/cameraCalibration/conf/icubSimEyes.ini: w 320)
  height: 240            # px: the image's height (icubSimEyes.ini: h 240)
  focal: 257.34          # px: the focal length, fx = fy, the principal point at the image centre
                         # (icubSimEyes.ini: fx = fy = 257.34)
  noise: 0.0             # SD of Gaussian noise added to every unit of each normalised map (camera noise;
                         # drawn per scene from the sub-epoch stream's own camera generator)
