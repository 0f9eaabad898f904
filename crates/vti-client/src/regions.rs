//! The energy of a world split across daemons: each region's daemon reports what its own soil
//! absorbed, per wheel and in total; the world's is their sum (energy is additive over the
//! soil, and every region splits its part among the wheels by the same load shares).

use vti_protocol::SoilEnergy;

/// Combines the regions' messages of each (wheel, tick) into the world's.
#[derive(Debug)]
pub(crate) struct RegionSum {
    regions: u32,
    /// Parts of (wheel, tick)s still waiting for a region.
    pending: Vec<Vec<SoilEnergy>>,
}

impl Default for RegionSum {
    fn default() -> Self {
        RegionSum { regions: 1, pending: Vec::new() }
    }
}

/// Most (wheel, tick)s waiting at once: a region that stopped answering leaves its parts here.
const MAX_PENDING: usize = 4 * vti_protocol::MAX_WHEELS;

impl RegionSum {
    /// The world has `regions` regions (a Register reply's; 0 from an older daemon: one).
    pub fn set_regions(&mut self, regions: u32) {
        if regions.max(1) != self.regions {
            self.regions = regions.max(1);
            self.pending.clear();
        }
    }

    /// One region's message; the world's once every region's part of its (wheel, tick) came.
    pub fn add(&mut self, e: SoilEnergy) -> Option<SoilEnergy> {
        if self.regions == 1 {
            return Some(e);
        }
        let k = match self.pending.iter().position(|p| p[0].wheel_id == e.wheel_id && p[0].tick == e.tick) {
            Some(k) => k,
            None => {
                if self.pending.len() == MAX_PENDING {
                    self.pending.remove(0);
                }
                self.pending.push(Vec::with_capacity(self.regions as usize));
                self.pending.len() - 1
            }
        };
        self.pending[k].push(e);
        if self.pending[k].len() < self.regions as usize {
            return None;
        }
        let mut parts = self.pending.remove(k);
        // Summed in one order whatever order the regions' messages came in.
        parts.sort_by(|a, b| a.energy_total_j.total_cmp(&b.energy_total_j).then(a.energy_step_j.total_cmp(&b.energy_step_j)));
        let mut world = SoilEnergy { energy_step_j: 0.0, energy_total_j: 0.0, power_w: 0.0, peak_sinkage_m: 0.0, ..parts[0] };
        for p in &parts {
            world.energy_step_j += p.energy_step_j;
            world.energy_total_j += p.energy_total_j;
            world.power_w += p.power_w;
            world.peak_sinkage_m = world.peak_sinkage_m.max(p.peak_sinkage_m);
            world.soil_step = world.soil_step.max(p.soil_step);
        }
        Some(world)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part(wheel: u32, tick: u64, step: f64, total: f64, peak: f64) -> SoilEnergy {
        SoilEnergy {
            wheel_id: wheel,
            tick,
            energy_step_j: step,
            energy_total_j: total,
            power_w: step * 20.0,
            peak_sinkage_m: peak,
            soil_step: tick + 1,
            ..Default::default()
        }
    }

    #[test]
    fn the_world_is_the_sum_of_its_regions_in_any_order() {
        let mut s = RegionSum::default();
        assert_eq!(s.add(part(0, 3, 1.0, 2.0, 0.1)).unwrap().energy_step_j, 1.0, "one region: as it came");
        s.set_regions(3);
        let parts = [part(2, 7, 0.1, 5.0, 0.01), part(2, 7, 0.2, 6.0, 0.03), part(2, 7, 0.3, 7.0, 0.02)];
        let mut sums = Vec::new();
        for (round, order) in [[0, 1, 2], [2, 1, 0], [1, 2, 0]].into_iter().enumerate() {
            // Another wheel's and another tick's parts in between do not mix in.
            assert!(s.add(part(1, 7 + 10 * round as u64, 9.0, 9.0, 0.5)).is_none());
            assert!(s.add(parts[order[0]]).is_none());
            assert!(s.add(part(2, 8 + 10 * round as u64, 9.0, 9.0, 0.5)).is_none());
            assert!(s.add(parts[order[1]]).is_none());
            let w = s.add(parts[order[2]]).unwrap();
            assert_eq!((w.wheel_id, w.tick, w.soil_step), (2, 7, 8));
            assert_eq!(w.peak_sinkage_m, 0.03);
            assert!((w.energy_total_j - 18.0).abs() < 1e-12 && (w.power_w - 12.0).abs() < 1e-12);
            sums.push(w.energy_step_j.to_bits());
        }
        assert!(sums.iter().all(|&b| b == sums[0]), "the same bits in every order");
    }

    #[test]
    fn a_silent_region_leaves_a_bounded_backlog() {
        let mut s = RegionSum::default();
        s.set_regions(2);
        for t in 0..1000 {
            assert!(s.add(part(0, t, 1.0, 1.0, 0.0)).is_none());
        }
        assert_eq!(s.pending.len(), MAX_PENDING);
        assert!(s.add(part(0, 999, 1.0, 1.0, 0.0)).is_some(), "the newest ticks still complete");
    }
}
