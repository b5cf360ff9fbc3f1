<?xml version="1.0"?>
<mavlink>
  <!-- fovtrack: the camera's processed frames and unlabeled detections for the guidance
       daemon. Ids 59000-59001, outside every dialect shipped with pymavlink 2.4.50
       (checked against all.xml).

       Frame: the vehicle's local NED frame, the one LOCAL_POSITION_NED reports (x north,
       y east, metres). Time: time_usec is time since vehicle boot (the clock of
       time_boot_ms), never UNIX time.

       A processed frame is one DETECTION_FRAME followed by det_count DETECTION messages that
       carry its frame_seq. det_count = 0 says "looked at this footprint and saw nothing",
       which the tracker uses as information; no standard message can say that.

       WIND (id 168) is ardupilotmega.xml's, copied as it stands there (same fields, so the
       same CRC extra as ArduPilot's): the one message of ArduPilot's own dialect the bundled
       sim-vehicle sends, as ArduPlane does, and the daemon reads.

       The generated module bridge/dialect/fovtrack.py is committed; regenerate it with
       pymavlink's mavgen (wire protocol 2.0, language Python3) from this file and the copies of
       common.xml, standard.xml and minimal.xml next to it. tests/test_bridge_dialect.py
       checks that the two agree. -->
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <messages>
    <message id="168" name="WIND">
      <description>Wind estimation.</description>
      <field type="float" name="direction" units="deg">Wind direction (that wind is coming from).</field>
      <field type="float" name="speed" units="m/s">Wind speed in ground plane.</field>
      <field type="float" name="speed_z" units="m/s">Vertical wind speed.</field>
    </message>
    <message id="59000" name="DETECTION_FRAME">
      <description>One processed camera frame: the ground footprint that was looked at, the camera pose it was cut from, and how many DETECTION messages of this frame follow (0: nothing seen). Sent by the camera component (MAV_COMP_ID_CAMERA) before the frame's detections.</description>
      <field type="uint64_t" name="time_usec" units="us">Capture time, since vehicle boot (same clock as time_boot_ms).</field>
      <field type="uint32_t" name="frame_seq">Frame sequence number, +1 per processed frame, wraps at 2^32.</field>
      <field type="uint8_t" name="det_count">Number of DETECTION messages with this frame_seq (0 to 255; 0: a look that saw nothing).</field>
      <field type="float[4]" name="fp_north" units="m">North (local NED x) of the footprint corners on the ground plane, in order front-right, front-left, back-left, back-right (a convex quadrilateral).</field>
      <field type="float[4]" name="fp_east" units="m">East (local NED y) of the footprint corners, same order as fp_north.</field>
      <field type="float" name="cam_north" units="m">Camera position north (local NED x) at capture.</field>
      <field type="float" name="cam_east" units="m">Camera position east (local NED y) at capture.</field>
      <field type="float" name="cam_height" units="m">Camera height above the ground plane the footprint was cut with (positive up).</field>
      <field type="float" name="roll" units="rad">Vehicle roll at capture, positive right wing down; the camera is body-fixed, looking along body z.</field>
      <field type="float" name="pitch" units="rad">Vehicle pitch at capture, positive nose up.</field>
      <field type="float" name="yaw" units="rad">Vehicle yaw (heading) at capture, clockwise from north, -pi..pi.</field>
    </message>
    <message id="59001" name="DETECTION">
      <description>One unlabeled detection of a processed frame: a ground position and its 2x2 covariance in local NED. Which target it belongs to is the tracker's problem.</description>
      <field type="uint64_t" name="time_usec" units="us">Capture time, since vehicle boot; equal to the DETECTION_FRAME's.</field>
      <field type="uint32_t" name="frame_seq">Sequence number of the DETECTION_FRAME this detection belongs to.</field>
      <field type="uint8_t" name="index">Index of this detection in its frame, 0 to det_count - 1.</field>
      <field type="float" name="x" units="m">Detected position north (local NED x).</field>
      <field type="float" name="y" units="m">Detected position east (local NED y).</field>
      <field type="float" name="cov_nn" units="m^2">Position covariance, north-north element (variance of x).</field>
      <field type="float" name="cov_ne" units="m^2">Position covariance, north-east element.</field>
      <field type="float" name="cov_ee" units="m^2">Position covariance, east-east element (variance of y).</field>
      <field type="float" name="score">Detection confidence, 0 to 1 (1: certain).</field>
    </message>
  </messages>
</mavlink>
