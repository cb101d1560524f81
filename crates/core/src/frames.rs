//! Reference-frame markers (zero-sized types) used as type parameters of
//! [`Pose`](crate::pose::Pose), [`Point`](crate::pose::Point) and friends.
//!
//! The letters are the paper's (Fig. 1): marker/target {t}, camera {c}, gimbal socket {z},
//! gimbal {g}, body {b}, NED {n}, ECEF {e}.

use std::fmt::Debug;

/// A reference frame. Implemented only by the zero-sized markers of this module.
pub trait Frame: Copy + Clone + Debug + Default + PartialEq + Send + Sync + 'static {
    /// The paper's letter for the frame (`"t"`, `"c"`, ...).
    const LETTER: &'static str;
    /// A human-readable name.
    const NAME: &'static str;
}

macro_rules! frame {
    ($(#[$doc:meta])* $name:ident, $letter:literal) => {
        $(#[$doc])*
        #[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
        pub struct $name;
        impl Frame for $name {
            const LETTER: &'static str = $letter;
            const NAME: &'static str = stringify!($name);
        }
    };
}

frame!(
    /// Marker (helipad, "target") frame {t}: origin at the marker centre, x right, y up, z out of
    /// the printed face (OpenCV's ArUco object frame). On the ground the pad is laid so that x
    /// points East and y North, i.e. {t} is ENU at the pad centre.
    Marker,
    "t"
);
frame!(
    /// Camera frame {c}: OpenCV convention, x right in the image, y down, z along the optical axis.
    Camera,
    "c"
);
frame!(
    /// Gimbal socket frame {z}: x along the optical axis, y towards image right, z towards image
    /// down (paper Sec. 2.3, Eq. 8 as clarified in DESIGN.md).
    Socket,
    "z"
);
frame!(
    /// Gimbal frame {g}. Identical to the socket for a static gimbal (paper Sec. 2.3).
    Gimbal,
    "g"
);
frame!(
    /// Body frame {b}: FRD (x forward/nose, y right, z down), origin at the centre of gravity.
    Body,
    "b"
);
frame!(
    /// Local North-East-Down tangent frame {n} about a reference point.
    Ned,
    "n"
);
frame!(
    /// Earth-Centred Earth-Fixed frame {e} (WGS84).
    Ecef,
    "e"
);
