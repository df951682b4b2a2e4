//! The Z-frames the twin knows: each one's rods, in the frame's
//! coordinates (mm), and the frames by name.

use super::ZFrame;

/// The ProstateBRP project's nine-fiducial template frame z003
/// (ProstateBRP/BRPRobot2021, `ProstateBRPInterface/Resources/Templates/zframe003.txt`,
/// "Fiducial 1" to "Fiducial 9"): sides at x = +-61 mm, the base at
/// y = -115 mm, each face's rods 70 mm apart and 70 mm long.
pub const Z003: ZFrame = ZFrame {
    name: "z003",
    rods: &[
        [[61.0, 35.0, 35.0], [61.0, 35.0, -35.0]],
        [[61.0, 35.0, -35.0], [61.0, -35.0, 35.0]],
        [[61.0, -35.0, 35.0], [61.0, -35.0, -35.0]],
        [[35.0, -115.0, 35.0], [35.0, -115.0, -35.0]],
        [[35.0, -115.0, -35.0], [-35.0, -115.0, 35.0]],
        [[-35.0, -115.0, 35.0], [-35.0, -115.0, -35.0]],
        [[-61.0, -35.0, 35.0], [-61.0, -35.0, -35.0]],
        [[-61.0, -35.0, -35.0], [-61.0, 35.0, 35.0]],
        [[-61.0, 35.0, 35.0], [-61.0, 35.0, -35.0]],
    ],
};

/// The ProstateBRP project's seven-fiducial frame z001 (`zframe001.txt`,
/// "Fiducial 1" to "Fiducial 7"): a 60 mm cube's three faces x = 30,
/// y = 30 and x = -30, neighbouring faces sharing their corner rod.
pub const Z001: ZFrame = ZFrame {
    name: "z001",
    rods: &[
        [[30.0, -30.0, -30.0], [30.0, -30.0, 30.0]],
        [[30.0, -30.0, 30.0], [30.0, 30.0, -30.0]],
        [[30.0, 30.0, -30.0], [30.0, 30.0, 30.0]],
        [[30.0, 30.0, 30.0], [-30.0, 30.0, -30.0]],
        [[-30.0, 30.0, -30.0], [-30.0, 30.0, 30.0]],
        [[-30.0, 30.0, 30.0], [-30.0, -30.0, -30.0]],
        [[-30.0, -30.0, -30.0], [-30.0, -30.0, 30.0]],
    ],
};

// The rest of the ProstateBRP ZFrameRegistration's topologies (its
// `configs.txt`: each face's diagonal starts at a point P and runs along a
// direction D whose z part is +-1, to z = -P_z; the face's two rods stand at
// the diagonal's ends, along z over +-|P_z|), written in the order z001 and
// z003 are: per face the rod at the diagonal's end, the diagonal from its
// end to its start, the rod at its start.

/// The nine-fiducial frame z002: sides at x = +-60 mm spanning y = +-35,
/// the base at y = 100 mm, 70 mm tall.
pub const Z002: ZFrame = ZFrame {
    name: "z002",
    rods: &[
        [[60.0, -35.0, 35.0], [60.0, -35.0, -35.0]],
        [[60.0, -35.0, 35.0], [60.0, 35.0, -35.0]],
        [[60.0, 35.0, 35.0], [60.0, 35.0, -35.0]],
        [[35.0, 100.0, 35.0], [35.0, 100.0, -35.0]],
        [[35.0, 100.0, 35.0], [-35.0, 100.0, -35.0]],
        [[-35.0, 100.0, 35.0], [-35.0, 100.0, -35.0]],
        [[-60.0, 35.0, 35.0], [-60.0, 35.0, -35.0]],
        [[-60.0, 35.0, 35.0], [-60.0, -35.0, -35.0]],
        [[-60.0, -35.0, 35.0], [-60.0, -35.0, -35.0]],
    ],
};

/// The nine-fiducial frame z004: z001's cube with its sides moved out to
/// x = +-40 mm, so that no rod is shared, 60 mm tall.
pub const Z004: ZFrame = ZFrame {
    name: "z004",
    rods: &[
        [[40.0, -30.0, 30.0], [40.0, -30.0, -30.0]],
        [[40.0, -30.0, 30.0], [40.0, 30.0, -30.0]],
        [[40.0, 30.0, 30.0], [40.0, 30.0, -30.0]],
        [[30.0, 30.0, 30.0], [30.0, 30.0, -30.0]],
        [[30.0, 30.0, 30.0], [-30.0, 30.0, -30.0]],
        [[-30.0, 30.0, 30.0], [-30.0, 30.0, -30.0]],
        [[-40.0, 30.0, 30.0], [-40.0, 30.0, -30.0]],
        [[-40.0, 30.0, 30.0], [-40.0, -30.0, -30.0]],
        [[-40.0, -30.0, 30.0], [-40.0, -30.0, -30.0]],
    ],
};

/// The nine-fiducial frame z005: sides at x = +-60.5 mm spanning y = +-50,
/// the base at y = -50 mm from x = -49.931 to 50.069, 100 mm tall.
pub const Z005: ZFrame = ZFrame {
    name: "z005",
    rods: &[
        [[60.5, 50.0, 50.0], [60.5, 50.0, -50.0]],
        [[60.5, 50.0, -50.0], [60.5, -50.0, 50.0]],
        [[60.5, -50.0, 50.0], [60.5, -50.0, -50.0]],
        [[50.069, -50.0, 50.0], [50.069, -50.0, -50.0]],
        [[50.069, -50.0, -50.0], [-49.931, -50.0, 50.0]],
        [[-49.931, -50.0, 50.0], [-49.931, -50.0, -50.0]],
        [[-60.5, -50.0, 50.0], [-60.5, -50.0, -50.0]],
        [[-60.5, -50.0, -50.0], [-60.5, 50.0, 50.0]],
        [[-60.5, 50.0, 50.0], [-60.5, 50.0, -50.0]],
    ],
};

/// The frames the twin knows, by name.
pub const FRAMES: [&ZFrame; 5] = [&Z001, &Z002, &Z003, &Z004, &Z005];

/// The frame called `name`.
pub fn frame(name: &str) -> Option<&'static ZFrame> {
    FRAMES
        .iter()
        .copied()
        .find(|f| f.name.eq_ignore_ascii_case(name))
}
