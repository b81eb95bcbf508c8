//! One DP step: relaxing the cells of one row from those of the row
//! before, on the widest vector lanes the CPU has.

/// One row pair's inputs for [`relax_row`].
pub(super) struct RowPair<'a> {
    pub(super) dt: f64,
    pub(super) w_cell: f64,
    /// d·Δλ for d = 0..=m/2.
    pub(super) dstep: &'a [f64],
    pub(super) adm_a: &'a [bool],
    pub(super) adm_b: &'a [bool],
    pub(super) rate_a: &'a [f64],
    pub(super) rate_b: &'a [f64],
    pub(super) mu_b: &'a [f64],
    pub(super) v_prev: &'a [f64],
    pub(super) m_prev: &'a [f64],
}

/// Work space of [`relax_row`]: the source row's cells padded by m/2 on
/// each side with their wrapped copies (so that j ± d needs no modulo), and
/// one lane per target cell. Allocated once.
#[derive(Clone, Debug)]
pub(super) struct RelaxWork {
    src_v: Vec<f64>,
    src_m: Vec<f64>,
    src_lim: Vec<f64>,
    uni: Vec<f64>,
    best: Vec<f64>,
    best_m: Vec<f64>,
    best_d: Vec<f64>,
    /// The passes write here and swap (a store of a select of the same
    /// address becomes a masked store, which is slow on some CPUs).
    next: Vec<f64>,
    next_m: Vec<f64>,
    next_d: Vec<f64>,
    open_up: Vec<f64>,
    open_down: Vec<f64>,
    lim_b: Vec<f64>,
}

impl RelaxWork {
    pub(super) fn new(m: usize) -> Self {
        let ext = m + 2 * (m / 2);
        RelaxWork {
            src_v: vec![f64::NEG_INFINITY; ext],
            src_m: vec![0.0; ext],
            src_lim: vec![0.0; ext],
            uni: vec![0.0; ext],
            best: vec![f64::NEG_INFINITY; m],
            best_m: vec![0.0; m],
            best_d: vec![0.0; m],
            next: vec![f64::NEG_INFINITY; m],
            next_m: vec![0.0; m],
            next_d: vec![0.0; m],
            open_up: vec![0.0; m],
            open_down: vec![0.0; m],
            lim_b: vec![0.0; m],
        }
    }
}

/// The DP step from row a to row b: every cell of b takes the best allowed
/// predecessor of a (score, then least motion, then the first found in the
/// order d = 0, +1, −1, +2, −2, …). Motion counts are whole numbers held
/// as f64 (exact). Returns whether any cell of b is reached. Branch-free
/// over the target cells, one pass per step length d (AVX2 code where the
/// CPU has it). All row slices have the grid's length m. No alloc.
pub(super) fn relax_row(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected at run time.
            return unsafe { relax_row_avx2(r, w, v_cur, m_cur, back) };
        }
    }
    relax_row_body(r, w, v_cur, m_cur, back)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn relax_row_avx2(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    relax_row_body(r, w, v_cur, m_cur, back)
}

/// The source cells d away in one direction, aligned with the targets.
struct Sources<'a> {
    v: &'a [f64],
    m: &'a [f64],
    lim: &'a [f64],
    uni: &'a [f64],
}

/// One step length d of a pass.
#[derive(Clone, Copy)]
struct Step {
    /// d·Δλ \[rad\].
    lim: f64,
    /// d.
    df: f64,
    /// w·d·Δλ.
    pen: f64,
}

/// One step length d, both directions (+d, then −d), for every target: an
/// arc stays open while its cells are admissible in either row; a source
/// within both rate bounds replaces the best (`cur` → `next`) if better.
/// Equal-length slices, no bounds checks and no branches in the loop, so
/// that it runs as vector code.
#[inline(always)]
fn relax_pass(
    src: [Sources<'_>; 2],
    lim_b: &[f64],
    st: Step,
    open: (&mut [f64], &mut [f64]),
    cur: (&[f64], &[f64], &[f64]),
    next: (&mut [f64], &mut [f64], &mut [f64]),
) {
    let [up, dn] = src;
    let it = open
        .0
        .iter_mut()
        .zip(open.1.iter_mut())
        .zip(
            next.0
                .iter_mut()
                .zip(next.1.iter_mut())
                .zip(next.2.iter_mut()),
        )
        .zip(cur.0.iter().zip(cur.1).zip(cur.2))
        .zip(lim_b)
        .zip(up.v.iter().zip(up.m).zip(up.lim).zip(up.uni))
        .zip(dn.v.iter().zip(dn.m).zip(dn.lim).zip(dn.uni));
    for ((((((ou, od), ((nv, nm), nd)), ((&b0, &m0), &d0)), &lb), u), dw) in it {
        let (mut b, mut bm, mut bd) = (b0, m0, d0);
        let mut take = |o: &mut f64, s: (((&f64, &f64), &f64), &f64), signed_d: f64| {
            let (((&sv, &sm), &sl), &un) = s;
            let on = *o * un;
            *o = on;
            let v = sv - st.pen;
            let mm = sm + st.df;
            // `&`, `|`: no short circuit, every lane computes the same
            let ok = (on > 0.0) & (st.lim <= lb) & (st.lim <= sl);
            let better = ok & ((v > b) | ((v == b) & (mm < bm)));
            b = if better { v } else { b };
            bm = if better { mm } else { bm };
            bd = if better { signed_d } else { bd };
        };
        take(ou, u, st.df);
        take(od, dw, -st.df);
        *nv = b;
        *nm = bm;
        *nd = bd;
    }
}

#[inline(always)]
fn relax_row_body(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    let m = v_cur.len();
    let half = m / 2;
    let ok_len = |l: usize| l >= m;
    if !(w.src_v.len() >= m + 2 * half
        && [w.best.len(), w.next.len(), w.lim_b.len(), w.open_up.len()]
            .into_iter()
            .all(ok_len)
        && [r.adm_a.len(), r.adm_b.len(), r.rate_a.len(), r.rate_b.len()]
            .into_iter()
            .all(ok_len)
        && [
            r.mu_b.len(),
            r.v_prev.len(),
            r.m_prev.len(),
            m_cur.len(),
            back.len(),
        ]
        .into_iter()
        .all(ok_len)
        && r.dstep.len() > half)
    {
        return false;
    }
    let mut lim_max = 0.0f64;
    for ((lb, &b), &rb) in w.lim_b[..m]
        .iter_mut()
        .zip(&r.adm_b[..m])
        .zip(&r.rate_b[..m])
    {
        let l = if b { r.dt * rb } else { -1.0 };
        *lb = l;
        lim_max = lim_max.max(l);
    }
    let mut pad = 0;
    while pad < half && r.dstep[pad + 1] <= lim_max {
        pad += 1;
    }
    // the source row, padded: ext index i holds cell (i + m − pad) mod m
    for (i0, j0, len) in [(0, m - pad, pad), (pad, 0, m), (pad + m, 0, pad)] {
        let (i1, j1) = (i0 + len, j0 + len);
        let dst = w.src_v[i0..i1]
            .iter_mut()
            .zip(&mut w.src_m[i0..i1])
            .zip(&mut w.src_lim[i0..i1])
            .zip(&mut w.uni[i0..i1]);
        let src = r.adm_a[j0..j1]
            .iter()
            .zip(&r.adm_b[j0..j1])
            .zip(&r.v_prev[j0..j1])
            .zip(&r.m_prev[j0..j1])
            .zip(&r.rate_a[j0..j1]);
        for ((((sv, sm), sl), su), ((((&a, &b), &vp), &mp), &ra)) in dst.zip(src) {
            *sv = if a { vp } else { f64::NEG_INFINITY };
            *sm = mp;
            *sl = r.dt * ra;
            *su = if a | b { 1.0 } else { 0.0 };
        }
    }
    // d = 0: the cell itself
    {
        let it = w.best[..m]
            .iter_mut()
            .zip(&mut w.best_m[..m])
            .zip(&mut w.best_d[..m])
            .zip(&mut w.open_up[..m])
            .zip(&mut w.open_down[..m])
            .zip(
                r.adm_b[..m]
                    .iter()
                    .zip(&w.src_v[pad..pad + m])
                    .zip(&w.src_m[pad..pad + m]),
            );
        for (((((bv, bm), bd), ou), od), ((&b, &v), &sm)) in it {
            let ok = b & (v > f64::NEG_INFINITY);
            *bv = if ok { v } else { f64::NEG_INFINITY };
            *bm = if ok { sm } else { f64::INFINITY };
            *bd = 0.0;
            *ou = if b { 1.0 } else { 0.0 };
            *od = *ou;
        }
    }
    for d in 1..=pad {
        let lim = r.dstep[d];
        let (up, down) = (pad + d, pad - d);
        relax_pass(
            [
                Sources {
                    v: &w.src_v[up..up + m],
                    m: &w.src_m[up..up + m],
                    lim: &w.src_lim[up..up + m],
                    uni: &w.uni[up..up + m],
                },
                Sources {
                    v: &w.src_v[down..down + m],
                    m: &w.src_m[down..down + m],
                    lim: &w.src_lim[down..down + m],
                    uni: &w.uni[down..down + m],
                },
            ],
            &w.lim_b[..m],
            Step {
                lim,
                df: d as f64,
                pen: r.w_cell * d as f64,
            },
            (&mut w.open_up[..m], &mut w.open_down[..m]),
            (&w.best[..m], &w.best_m[..m], &w.best_d[..m]),
            (&mut w.next[..m], &mut w.next_m[..m], &mut w.next_d[..m]),
        );
        core::mem::swap(&mut w.best, &mut w.next);
        core::mem::swap(&mut w.best_m, &mut w.next_m);
        core::mem::swap(&mut w.best_d, &mut w.next_d);
    }
    let mut any = false;
    let mi = m as i64;
    let it = v_cur[..m]
        .iter_mut()
        .zip(&mut m_cur[..m])
        .zip(&mut back[..m])
        .zip(w.best[..m].iter().zip(&w.best_m[..m]).zip(&w.best_d[..m]))
        .zip(&r.mu_b[..m]);
    for (jt, ((((vc, mc), bk), ((&bv, &bm), &bd)), &mu)) in it.enumerate() {
        let reached = bv > f64::NEG_INFINITY;
        *vc = if reached { bv + mu } else { f64::NEG_INFINITY };
        *mc = bm;
        let j = jt as i64 + bd as i64;
        let j = if j < 0 {
            j + mi
        } else if j >= mi {
            j - mi
        } else {
            j
        };
        // unreached cells' entries are never read
        *bk = j as u16;
        any |= reached;
    }
    any
}
