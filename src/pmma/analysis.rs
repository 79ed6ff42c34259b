//! Measurements on a finished run: the crack speed fitted over the tip window, the front's own
//! speed without link-ups, and the branching of the broken-bond cloud.

use super::{Branching, TipSample};
use crate::model::Model;

/// Speed (m/s) of the front itself between tips a and b: the tip's advance without the
/// link-ups (single advances longer than `jump`, where the crack joins a crack that broke ahead
/// of it) over the time it took. None with fewer than 3 samples in the window, or when every
/// advance in it is a link-up: the front then has no advance of its own to time (0 would read
/// as an arrest).
pub fn front_speed(tip: &[TipSample], a: f64, b: f64, jump: f64) -> Option<f64> {
    let s: Vec<&TipSample> = tip.iter().filter(|s| s.tip >= a && s.tip <= b).collect();
    if s.len() < 3 {
        return None;
    }
    let own: Vec<f64> = s
        .windows(2)
        .map(|w| w[1].tip - w[0].tip)
        .filter(|&dx| dx <= jump)
        .collect();
    // Summed from +0: an empty f64 sum is -0.0, printed `-0`.
    let advance = own.iter().fold(0.0, |a, dx| a + dx);
    let span = s[s.len() - 1].t - s[0].t;
    (span > 0.0 && !own.is_empty()).then(|| advance / span)
}

/// Least-squares slope of tip against time over samples with tip in [a, b].
pub fn fit_speed(tip: &[TipSample], a: f64, b: f64) -> Option<f64> {
    let s: Vec<&TipSample> = tip.iter().filter(|s| s.tip >= a && s.tip <= b).collect();
    if s.len() < 3 {
        return None;
    }
    let n = s.len() as f64;
    let (mt, mx) = (
        s.iter().map(|s| s.t).sum::<f64>() / n,
        s.iter().map(|s| s.tip).sum::<f64>() / n,
    );
    let sxx: f64 = s.iter().map(|s| (s.t - mt) * (s.t - mt)).sum();
    let sxy: f64 = s.iter().map(|s| (s.t - mt) * (s.tip - mx)).sum();
    if sxx > 0.0 {
        Some(sxy / sxx)
    } else {
        None
    }
}

/// Fronts of the broken-bond cloud: for each x column of width d, the y-runs of broken bonds
/// separated by more than 2 d. Returns the branching summary.
pub(super) fn analyse_branching(m: &Model, y_mid: f64, tip: &[TipSample]) -> Branching {
    let d = m.lattice().spacing;
    let log = m.broken_log();
    if log.is_empty() {
        return Branching::default();
    }
    let nx = (m.lattice().bounds().1[0] / d).round() as usize + 1;
    let mut cols: Vec<Vec<(f64, f64)>> = vec![Vec::new(); nx];
    for b in log {
        let c = ((b.midpoint[0] / d).round() as usize).min(nx - 1);
        cols[c].push((b.midpoint[1], b.time));
    }
    let mut fronts = vec![0usize; nx];
    let mut first_t = vec![f64::INFINITY; nx];
    for (c, v) in cols.iter_mut().enumerate() {
        if v.is_empty() {
            continue;
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut runs = 1;
        for w in v.windows(2) {
            if w[1].0 - w[0].0 > 2.0 * d {
                runs += 1;
            }
        }
        fronts[c] = runs;
        // Only runs away from the centre plane count as branches.
        if runs >= 2 && v.iter().any(|(y, _)| (y - y_mid).abs() > 2.0 * d) {
            first_t[c] = v
                .iter()
                .filter(|(y, _)| (y - y_mid).abs() > 2.0 * d)
                .map(|p| p.1)
                .fold(f64::INFINITY, f64::min);
        } else if runs >= 2 {
            fronts[c] = 1;
        }
    }
    let mut best = (0usize, 0usize);
    let mut c = 0;
    while c < nx {
        if fronts[c] >= 2 {
            let s = c;
            // Allow one-column gaps inside a split.
            while c < nx && (fronts[c] >= 2 || (c + 1 < nx && fronts[c + 1] >= 2)) {
                c += 1;
            }
            if c - s > best.1 - best.0 {
                best = (s, c);
            }
        }
        c += 1;
    }
    let mut out = Branching {
        split_length: (best.1 - best.0) as f64 * d,
        ..Default::default()
    };
    if out.split_length > 0.0 {
        let (cx, ct) = (best.0..best.1)
            .map(|c| (c, first_t[c]))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        out.onset_x = cx as f64 * d;
        out.onset_t = ct;
        let before: Vec<TipSample> = tip
            .iter()
            .copied()
            .filter(|s| s.t <= ct && s.t >= ct - 3e-6)
            .collect();
        out.speed_before = fit_speed(&before, 0.0, f64::INFINITY).unwrap_or(f64::NAN);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{fit_speed, front_speed};
    use crate::pmma::TipSample;

    #[test]
    fn front_speed_leaves_out_link_ups_and_equals_the_fit_without_them() {
        let s = |t_us: f64, mm: f64| TipSample {
            t: t_us * 1e-6,
            tip: mm * 1e-3,
        };
        // 1 mm per us (1000 m/s), with a 5 mm link-up between 2.0 and 2.1 us.
        let tip = [
            s(0.0, 8.0),
            s(1.0, 9.0),
            s(2.0, 10.0),
            s(2.1, 15.0),
            s(3.1, 16.0),
        ];
        let v = front_speed(&tip, 8e-3, 28e-3, 2e-3).unwrap();
        assert!((v - 3e-3 / 3.1e-6).abs() < 1e-9 * v, "{v}");
        // A steady front: both measures give its speed.
        let steady: Vec<TipSample> = (0..10).map(|k| s(k as f64, 8.0 + 0.5 * k as f64)).collect();
        let (f, g) = (
            front_speed(&steady, 8e-3, 28e-3, 0.6e-3).unwrap(),
            fit_speed(&steady, 8e-3, 28e-3).unwrap(),
        );
        assert!(
            (f - 500.0).abs() < 1e-9 && (g - 500.0).abs() < 1e-9,
            "{f} {g}"
        );
        // Samples outside the window do not count; fewer than 3 inside give none.
        assert!(front_speed(&tip[..2], 8e-3, 28e-3, 0.5e-3).is_none());
        // A front that only links up has no speed of its own (not 0, and not -0); one that
        // stands still has speed +0.
        let jumps = [s(0.0, 8.0), s(1.0, 12.0), s(2.0, 16.0)];
        assert!(front_speed(&jumps, 8e-3, 28e-3, 2e-3).is_none());
        let still = [s(0.0, 8.0), s(1.0, 8.0), s(2.0, 8.0)];
        let v = front_speed(&still, 8e-3, 28e-3, 2e-3).unwrap();
        assert!(v == 0.0 && v.is_sign_positive(), "{v}");
    }
}
