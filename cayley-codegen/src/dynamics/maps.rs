//! The generated state maps of the `angles` and `mrp` declarations, the associated constants
//! `ANGLES`, `MRP_BLOCKS` and `CYCLIC`, and the doc lines naming the declared and the cyclic
//! coordinates.
//!
//! `map_state` (Cayley state y = [q; ω]) returns `false` at once while every declared coordinate
//! is inside its chart (θ ∈ (−π, π], |s|² ≤ 1); otherwise it forms q̇ = A(q)ω
//! (`qdot_from_omega`), wraps the angles (q̇ unchanged; an angle that is also cyclic, like a wheel
//! angle, is instead kept within ±64π by whole turns with `cayley_runtime::maps::shift_turns`,
//! because the Cayley form needs many more steps while a spinning cyclic angle is small), switches the MRP blocks with |s| > 1 to
//! their shadow sets (their q̇ entries mapped by `cayley_runtime::maps::mrp_shadow`) and recomputes
//! ω = A(q′)⁻¹q̇′ (`omega_from_qdot`): the physical velocity is kept. The fictitious coordinates
//! of a padded model are never moved (their ω entries are recomputed with the others).
//! `lagrange_map_state` does the same on the Lagrange state [q; q̇]. Both are straight-line code
//! with one `if` per MRP block: no loop, no allocation, no panic (indices are constants within
//! the arrays' fixed lengths).

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use crate::model::SymbolicModel;

/// What the declarations add to the generated type.
pub(super) struct MapItems {
    /// `ANGLES`, `MRP_BLOCKS`, `CYCLIC` (always generated, possibly empty).
    pub consts: TokenStream,
    /// `map_state` and `lagrange_map_state` (only with declarations).
    pub methods: TokenStream,
    /// `OdeSystem::map_state` forwarding to `map_state` (only with declarations).
    pub forward: TokenStream,
    /// Doc attributes of the type (each after an empty line): the declarations and the cyclic
    /// coordinates.
    pub docs: TokenStream,
}

fn lit(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// The constants, maps and doc lines of `model` (M = `m` padded coordinates).
pub(super) fn map_items(model: &SymbolicModel, m: usize) -> MapItems {
    let cyclic = model.cyclic();
    let name = |i: &usize| format!("`{}`", model.coords[*i]);
    let list = |ids: &[usize]| ids.iter().map(name).collect::<Vec<_>>().join(", ");
    let mut docs = Vec::new();
    if !model.angles.is_empty() {
        docs.push(format!(
            "Angles: {} — the model is 2π-periodic in each (checked); `map_state` wraps them \
             into (−π, π].",
            list(&model.angles)
        ));
        let shifted: Vec<usize> = model
            .angles
            .iter()
            .copied()
            .filter(|i| cyclic.contains(i))
            .collect();
        if !shifted.is_empty() {
            docs.push(format!(
                "Cyclic angles: {} — not wrapped but kept within ±64π by whole turns, never near \
                 zero: the Cayley form reads them as Cayley parameters, and a small spinning one \
                 costs it many more steps than a large one.",
                list(&shifted)
            ));
        }
    }
    for b in &model.mrp_blocks {
        docs.push(format!(
            "MRP block: [{}] — modified Rodrigues parameters (checked: T is invariant and f a \
             covector under the shadow set s′ = −s/|s|²); `map_state` switches to the shadow set \
             when |s| > 1.",
            list(b)
        ));
    }
    if !cyclic.is_empty() {
        docs.push(format!(
            "Cyclic coordinates: {} — T and f do not depend on them; they may be re-centred \
             without changing the dynamics.",
            list(&cyclic)
        ));
    }
    let docs = docs.iter().map(|d| {
        let d = format!(" {d}");
        quote!(#[doc = ""] #[doc = #d])
    });
    let docs = quote!(#(#docs)*);
    let (na, nb, nc) = (
        lit(model.angles.len()),
        lit(model.mrp_blocks.len()),
        lit(cyclic.len()),
    );
    let angles = model.angles.iter().map(|&i| lit(i));
    let blocks = model.mrp_blocks.iter().map(|b| {
        let b = b.iter().map(|&i| lit(i));
        quote!([#(#b),*])
    });
    let cyc = cyclic.iter().map(|&i| lit(i));
    let consts = quote! {
        /// 0-based indices of the coordinates declared `angles` (2π-periodic; `map_state` wraps
        /// them into (−π, π], or a cyclic one within ±`cayley_runtime::maps::TURNS_LIMIT` by
        /// whole turns).
        pub const ANGLES: [usize; #na] = [#(#angles),*];
        /// 0-based coordinate indices of each `mrp` block (modified Rodrigues parameters;
        /// `map_state` switches a block with |s| > 1 to its shadow set).
        pub const MRP_BLOCKS: [[usize; 3]; #nb] = [#(#blocks),*];
        /// 0-based indices of the cyclic coordinates: T and f do not depend on them (structurally),
        /// so they may be re-centred without changing the dynamics.
        pub const CYCLIC: [usize; #nc] = [#(#cyc),*];
    };
    if model.angles.is_empty() && model.mrp_blocks.is_empty() {
        return MapItems {
            consts,
            methods: TokenStream::new(),
            forward: TokenStream::new(),
            docs,
        };
    }
    let d = lit(2 * m);
    MapItems {
        consts,
        methods: methods(model, m),
        forward: quote! {
            /// The state map [`Self::map_state`] (angles wrapped, MRP blocks switched to their
            /// shadow sets, the physical velocity kept).
            fn map_state(&self, t: f64, y: &mut [f64; #d]) -> bool {
                Self::map_state(self, t, y)
            }
        },
        docs,
    }
}

/// The angles' part of the maps: per angle, the test that it is outside its chart (on `y`) and
/// the map of the Cayley state's copy `q` and of the Lagrange state `y`. An angle that is also
/// cyclic is kept within ±`TURNS_LIMIT` by whole turns (`maps::shift_turns`), the others wrapped
/// into (−π, π].
fn angle_maps(model: &SymbolicModel) -> [Vec<TokenStream>; 3] {
    let pi = quote!(::core::f64::consts::PI);
    let maps = quote!(::cayley_runtime::maps);
    let limit = quote!(#maps::TURNS_LIMIT);
    let cyclic = model.cyclic();
    let [mut outside, mut cayley, mut lagrange] = [Vec::new(), Vec::new(), Vec::new()];
    for &i in &model.angles {
        let shifted = cyclic.contains(&i);
        let i = lit(i);
        if shifted {
            outside.push(quote!(y[#i].abs() > #limit));
            cayley.push(quote!(changed |= #maps::shift_turns(&mut q[#i], #limit);));
            lagrange.push(quote!(changed |= #maps::shift_turns(&mut y[#i], #limit);));
        } else {
            outside.push(quote!(y[#i] <= -#pi || y[#i] > #pi));
            cayley.push(quote!(changed |= #maps::wrap_angle(&mut q[#i]);));
            lagrange.push(quote!(changed |= #maps::wrap_angle(&mut y[#i]);));
        }
    }
    [outside, cayley, lagrange]
}

/// `map_state` and `lagrange_map_state`.
fn methods(model: &SymbolicModel, m: usize) -> TokenStream {
    let d = lit(2 * m);
    let maps = quote!(::cayley_runtime::maps);
    // On `y`; the Cayley state's maps work on local copies q, qd (= A(q) ω), the Lagrange
    // state's on y itself.
    let [mut outside, mut cayley, mut lagrange] = angle_maps(model);
    for b in &model.mrp_blocks {
        let [a, b, c] = b.map(lit);
        outside.push(quote!(y[#a] * y[#a] + y[#b] * y[#b] + y[#c] * y[#c] > 1.0));
    }
    for b in &model.mrp_blocks {
        let [a, b2, c] = b.map(lit);
        let [av, bv, cv] = b.map(|i| lit(m + i));
        cayley.push(quote! {{
            let mut s = [q[#a], q[#b2], q[#c]];
            let mut sd = [qd[#a], qd[#b2], qd[#c]];
            if #maps::mrp_shadow(&mut s, &mut sd) {
                q[#a] = s[0]; q[#b2] = s[1]; q[#c] = s[2];
                qd[#a] = sd[0]; qd[#b2] = sd[1]; qd[#c] = sd[2];
                changed = true;
            }
        }});
        lagrange.push(quote! {{
            let mut s = [y[#a], y[#b2], y[#c]];
            let mut sd = [y[#av], y[#bv], y[#cv]];
            if #maps::mrp_shadow(&mut s, &mut sd) {
                y[#a] = s[0]; y[#b2] = s[1]; y[#c] = s[2];
                y[#av] = sd[0]; y[#bv] = sd[1]; y[#cv] = sd[2];
                changed = true;
            }
        }});
    }
    let outside = outside
        .into_iter()
        .reduce(|a, b| quote!(#a || #b))
        .unwrap_or_else(|| quote!(false));
    let qd_mut = if model.mrp_blocks.is_empty() {
        quote!()
    } else {
        quote!(mut)
    };
    let q_in = (0..m).map(lit);
    let w_in = (m..2 * m).map(lit);
    let declared: Vec<usize> = {
        let mut v = model.angles.clone();
        v.extend(model.mrp_blocks.iter().flatten());
        v.sort_unstable();
        v
    };
    let q_out = declared.iter().map(|&i| {
        let i = lit(i);
        quote!(y[#i] = q[#i];)
    });
    let w_out = (0..m).map(|i| {
        let (i, iv) = (lit(i), lit(m + i));
        quote!(y[#iv] = w[#i];)
    });
    quote! {
        /// Maps the Cayley state y = [q; ω] to an equivalent one inside the declared charts: the
        /// `angles` wrapped into (−π, π] (a cyclic one instead kept within
        /// ±`cayley_runtime::maps::TURNS_LIMIT` by whole turns, never near zero), each `mrp` block with |s| > 1 switched to its shadow set
        /// s′ = −s/|s|², ω recomputed from the mapped q and the (mapped) physical velocity q̇, so
        /// the motion is unchanged. Returns whether y changed; `false` at once (no kinematics)
        /// while every declared coordinate is inside its chart. Fictitious coordinates are left
        /// alone. Called by the integrators after each accepted step (`OdeSystem::map_state`).
        pub fn map_state(&self, _t: f64, y: &mut [f64; #d]) -> bool {
            let outside = #outside;
            if !outside {
                return false;
            }
            let mut q = [#(y[#q_in]),*];
            let w = [#(y[#w_in]),*];
            let #qd_mut qd = self.qdot_from_omega(&q, &w);
            let mut changed = false;
            #(#cayley)*
            if !changed {
                return false;
            }
            let w = self.omega_from_qdot(&q, &qd);
            #(#q_out)*
            #(#w_out)*
            true
        }

        /// [`Self::map_state`] on the Lagrange state y = [q; q̇] (the state of
        /// [`Self::lagrange_rhs`]): the same charts, the velocities of each switched MRP block
        /// mapped by the switch. Returns whether y changed.
        pub fn lagrange_map_state(&self, _t: f64, y: &mut [f64; #d]) -> bool {
            let mut changed = false;
            #(#lagrange)*
            changed
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::dynamics::tests::{fixture, squashed};

    /// The Cayley state's `map_state` reads q from y[..M] and ω from y[M..2M], and writes back
    /// the declared coordinates and every ω (M = 3).
    #[test]
    fn map_state_reads_and_writes_the_whole_state() {
        let (_, gen) = fixture("rigid_mrp");
        let code = squashed(&gen.code);
        assert!(code.contains("letmutq=[y[0],y[1],y[2]];letw=[y[3],y[4],y[5]];"));
        assert!(code.contains("y[0]=q[0];y[1]=q[1];y[2]=q[2];y[3]=w[0];y[4]=w[1];y[5]=w[2];true"));
    }
}
