BEGIN TRANSACTION;
CREATE TABLE positions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE COLLATE NOCASE,
    joints TEXT NOT NULL,
    gripper REAL,
    ord INTEGER NOT NULL,
    updated REAL NOT NULL
);
INSERT INTO "positions" VALUES(1,'home','[0.0, 0.0, 0.0, 0.0, 0.0]',40.0,1,1.79749184583807492259e+09);
INSERT INTO "positions" VALUES(2,'pick','[30.5, -20.0, 45.0, 0.0, 10.0]',NULL,2,1.79749184584185647968e+09);
INSERT INTO "positions" VALUES(3,'place','[-30.0, 10.0, 20.0, 5.0, -15.0]',NULL,3,1.797491845845127821e+09);
CREATE TABLE program_steps (
    program_id INTEGER NOT NULL REFERENCES programs(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    type TEXT NOT NULL,
    position_id INTEGER REFERENCES positions(id),
    params TEXT NOT NULL,
    PRIMARY KEY (program_id, idx)
);
INSERT INTO "program_steps" VALUES(1,0,'move',1,'{"type": "move", "position_id": 1, "kind": "joint", "speed_percent": null, "action": null, "angle": null, "seconds": null}');
INSERT INTO "program_steps" VALUES(1,1,'move',2,'{"type": "move", "position_id": 2, "kind": "linear", "speed_percent": 40.0, "action": null, "angle": null, "seconds": null}');
INSERT INTO "program_steps" VALUES(1,2,'gripper',NULL,'{"type": "gripper", "position_id": null, "kind": "joint", "speed_percent": null, "action": "close", "angle": null, "seconds": null}');
INSERT INTO "program_steps" VALUES(1,3,'wait',NULL,'{"type": "wait", "position_id": null, "kind": "joint", "speed_percent": null, "action": null, "angle": null, "seconds": 0.25}');
INSERT INTO "program_steps" VALUES(1,4,'move',3,'{"type": "move", "position_id": 3, "kind": "joint", "speed_percent": 75.5, "action": null, "angle": null, "seconds": null}');
INSERT INTO "program_steps" VALUES(1,5,'gripper',NULL,'{"type": "gripper", "position_id": null, "kind": "joint", "speed_percent": null, "action": null, "angle": 30.0, "seconds": null}');
INSERT INTO "program_steps" VALUES(1,6,'gripper',NULL,'{"type": "gripper", "position_id": null, "kind": "joint", "speed_percent": null, "action": "open", "angle": null, "seconds": null}');
INSERT INTO "program_steps" VALUES(2,0,'wait',NULL,'{"type": "wait", "position_id": null, "kind": "joint", "speed_percent": null, "action": null, "angle": null, "seconds": 1.0}');
CREATE TABLE programs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE COLLATE NOCASE,
    loops INTEGER NOT NULL DEFAULT 1,
    updated REAL NOT NULL
);
INSERT INTO "programs" VALUES(1,'pick and place',3,1.79749184584902477268e+09);
INSERT INTO "programs" VALUES(2,'forever',0,1.79749184585384678839e+09);
CREATE TABLE schema_version (version INTEGER PRIMARY KEY, applied REAL NOT NULL);
INSERT INTO "schema_version" VALUES(1,1.79749184583174347875e+09);
INSERT INTO "schema_version" VALUES(2,1.79749184583195590974e+09);
CREATE TABLE settings (key TEXT PRIMARY KEY, value TEXT NOT NULL);
INSERT INTO "settings" VALUES('last_pose','{"joints": [1, 2, 3, 4, 5], "gripper": 30}');
CREATE INDEX program_steps_position ON program_steps(position_id);
DELETE FROM "sqlite_sequence";
INSERT INTO "sqlite_sequence" VALUES('positions',3);
INSERT INTO "sqlite_sequence" VALUES('programs',2);
COMMIT;
