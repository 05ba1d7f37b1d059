-- Schema version 3: the robot a study co-designs. robot_json is the robot's record (where it
-- came from: the built-in iRonCub-Mk3 or a URDF, package root and variation spec, with a
-- SHA-256 of every file it was built from); resume, replay and exports rebuild the robot from
-- it and refuse a changed file. NULL: a study created before robots were recorded, which
-- co-designs the built-in iRonCub-Mk3 with its own variation spec.
ALTER TABLE studies ADD COLUMN robot_json TEXT;
