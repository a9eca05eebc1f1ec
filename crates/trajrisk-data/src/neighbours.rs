//! The 11 surrounding vehicles of a target by lane adjacency, in the slots of the paper's
//! social tensor (eq. 8).
//!
//! Lanes are counted from the left (index 0 = leftmost), so the left lane of lane `k` is
//! `k - 1` and the right lane `k + 1`, left and right as seen by the driver. In the own lane:
//! the nearest vehicle ahead (`ef`), the second ahead (`eff`), the nearest behind (`eb`). In
//! each adjacent lane: the vehicle alongside (`la`/`ra`: the boxes overlap longitudinally; the
//! one with the smallest gap between centres if several), the nearest and second-nearest ahead
//! of it (`lf`, `lff`), the nearest behind (`lb`). Positions are box centres; "ahead" means a
//! larger road x.

/// Slot names in storage order (the second axis of `sv_hist`); defined once in core, where
/// scenes name the slot of each context vehicle.
pub const SLOTS: [&str; 11] = trajrisk_core::scene::CONTEXT_SLOTS;

/// Number of surrounding-vehicle slots.
pub const N_SLOTS: usize = 11;

/// Storage index of each slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Slot {
    Ef = 0,
    Eff,
    Eb,
    Lf,
    Lff,
    La,
    Lb,
    Rf,
    Rff,
    Ra,
    Rb,
}

/// Position of each cell of the social tensor H (4 rows x 3 columns, eq. 8): `None` is the
/// target itself (row 2, column 1). Rows run from far ahead to behind, columns left, own, right.
pub const GRID: [[Option<Slot>; 3]; 4] = [
    [Some(Slot::Lff), Some(Slot::Eff), Some(Slot::Rff)],
    [Some(Slot::Lf), Some(Slot::Ef), Some(Slot::Rf)],
    [Some(Slot::La), None, Some(Slot::Ra)],
    [Some(Slot::Lb), Some(Slot::Eb), Some(Slot::Rb)],
];

/// What neighbour selection needs of one vehicle at t0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Caller's handle (e.g. a track index), returned in the slots.
    pub key: u32,
    /// Box-centre longitudinal position, m.
    pub x_m: f64,
    /// Lane index, 0 = leftmost.
    pub lane: i16,
    /// Box length, m.
    pub length_m: f64,
}

/// Nearest and second nearest by a distance, ties broken by key.
#[derive(Debug, Clone, Copy, Default)]
struct Best2 {
    first: Option<(f64, u32)>,
    second: Option<(f64, u32)>,
}

impl Best2 {
    fn offer(&mut self, d: f64, key: u32) {
        let better = |a: (f64, u32), b: Option<(f64, u32)>| {
            b.is_none_or(|b| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1))
        };
        let c = (d, key);
        if better(c, self.first) {
            self.second = self.first;
            self.first = Some(c);
        } else if better(c, self.second) {
            self.second = Some(c);
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct LaneSearch {
    ahead: Best2,
    alongside: Best2,
    behind: Best2,
}

/// Fills the 11 slots of `target` from the vehicles `others` on the same carriageway at the
/// same instant (the target itself may be among them; it is skipped by key).
pub fn select(target: &Placed, others: &[Placed]) -> [Option<u32>; N_SLOTS] {
    // [left, own, right]
    let mut lanes = [LaneSearch::default(); 3];
    for o in others {
        if o.key == target.key {
            continue;
        }
        let side = i32::from(o.lane) - i32::from(target.lane);
        if !(-1..=1).contains(&side) {
            continue;
        }
        let s = &mut lanes[(side + 1) as usize];
        let dx = o.x_m - target.x_m;
        if side != 0 && dx.abs() < 0.5 * (o.length_m + target.length_m) {
            s.alongside.offer(dx.abs(), o.key);
        } else if dx > 0.0 {
            s.ahead.offer(dx, o.key);
        } else {
            s.behind.offer(-dx, o.key);
        }
    }
    let key = |b: Option<(f64, u32)>| b.map(|(_, k)| k);
    let [left, own, right] = lanes;
    let mut slots = [None; N_SLOTS];
    slots[Slot::Ef as usize] = key(own.ahead.first);
    slots[Slot::Eff as usize] = key(own.ahead.second);
    slots[Slot::Eb as usize] = key(own.behind.first);
    slots[Slot::Lf as usize] = key(left.ahead.first);
    slots[Slot::Lff as usize] = key(left.ahead.second);
    slots[Slot::La as usize] = key(left.alongside.first);
    slots[Slot::Lb as usize] = key(left.behind.first);
    slots[Slot::Rf as usize] = key(right.ahead.first);
    slots[Slot::Rff as usize] = key(right.ahead.second);
    slots[Slot::Ra as usize] = key(right.alongside.first);
    slots[Slot::Rb as usize] = key(right.behind.first);
    slots
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(key: u32, x_m: f64, lane: i16) -> Placed {
        Placed {
            key,
            x_m,
            lane,
            length_m: 5.0,
        }
    }

    #[test]
    fn full_neighbourhood_fills_every_slot() {
        let target = car(0, 100.0, 1);
        let others = [
            target,
            car(1, 120.0, 1),  // ef
            car(2, 150.0, 1),  // eff
            car(3, 170.0, 1),  // third ahead: dropped
            car(4, 80.0, 1),   // eb
            car(5, 60.0, 1),   // second behind: dropped
            car(6, 110.0, 0),  // lf (gap 10 > 5: not alongside)
            car(7, 130.0, 0),  // lff
            car(8, 103.0, 0),  // la (overlap)
            car(9, 90.0, 0),   // lb
            car(10, 125.0, 2), // rf
            car(11, 140.0, 2), // rff
            car(12, 97.0, 2),  // ra
            car(13, 70.0, 2),  // rb
            car(14, 100.0, 3), // two lanes away: ignored
        ];
        let slots = select(&target, &others);
        assert_eq!(
            slots,
            [
                Some(1),
                Some(2),
                Some(4),
                Some(6),
                Some(7),
                Some(8),
                Some(9),
                Some(10),
                Some(11),
                Some(12),
                Some(13)
            ]
        );
    }

    #[test]
    fn leftmost_lane_has_no_left_neighbours() {
        let target = car(0, 0.0, 0);
        let others = [car(1, 10.0, 0), car(2, -3.0, 1), car(3, -30.0, 1)];
        let slots = select(&target, &others);
        assert_eq!(slots[Slot::Ef as usize], Some(1));
        assert!(
            slots[Slot::Lf as usize..=Slot::Lb as usize]
                .iter()
                .all(Option::is_none)
        );
        assert_eq!(slots[Slot::Ra as usize], Some(2));
        assert_eq!(slots[Slot::Rb as usize], Some(3));
        assert_eq!(slots[Slot::Eb as usize], None);
    }

    #[test]
    fn alongside_is_the_closest_overlapping_box_and_the_other_moves_on() {
        let target = car(0, 0.0, 1);
        // Both overlap the target (|dx| < 5): the nearer is alongside; the other is not
        // promoted to "ahead" because it still overlaps.
        let others = [car(1, 4.0, 0), car(2, 1.0, 0), car(3, 12.0, 0)];
        let slots = select(&target, &others);
        assert_eq!(slots[Slot::La as usize], Some(2));
        assert_eq!(slots[Slot::Lf as usize], Some(3));
        assert_eq!(slots[Slot::Lff as usize], None);
    }

    #[test]
    fn grid_holds_each_slot_once() {
        let mut seen = [0; N_SLOTS];
        for row in GRID {
            for cell in row.into_iter().flatten() {
                seen[cell as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1));
    }
}
