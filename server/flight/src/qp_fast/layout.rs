//! The multistage shape [`FastQp`](super::FastQp) expects, and its recognition in a [`QpProblem`]:
//! states x_0 … x_N (nx each) first, then input groups; equality rows x_0 = b_0 and
//! x_{k+1} − A_k x_k − Σ B_{k,g} u_g = c_k; cost blocks only within one knot's states or
//! between inputs; boxes only on inputs.

use crate::mpc::grid::{Grid, JOINT_INPUTS, KNOTS, THROTTLE_INPUTS};
use crate::mpc::problem::{ds_offset, v_offset};
use crate::qp::{QpError, QpProblem};
use crate::sizes::{NS, NV, NX};

/// A block of input variables: its first column and size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputGroup {
    pub column: usize,
    pub size: usize,
}

/// Which input groups drive which stage (a group used by several stages is one shared input).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageLayout {
    /// State size.
    pub nx: usize,
    /// Number of stages N (knots x_0 … x_N).
    pub stages: usize,
    /// Input groups, their columns tiling the columns after the states in order.
    pub groups: Vec<InputGroup>,
    /// Groups acting in each stage k = 0 … N−1.
    pub stage_groups: Vec<Vec<usize>>,
}

impl StageLayout {
    /// The MPC's layout (problem.rs): Δs_σ(k) and v_τ(k) drive stage k.
    pub fn mpc() -> Self {
        let mut groups = Vec::new();
        for j in 0..JOINT_INPUTS {
            groups.push(InputGroup {
                column: ds_offset(j),
                size: NS,
            });
        }
        for j in 0..THROTTLE_INPUTS {
            groups.push(InputGroup {
                column: v_offset(j),
                size: NV,
            });
        }
        let stage_groups = (0..KNOTS)
            .map(|k| vec![Grid::joint_input(k), JOINT_INPUTS + Grid::throttle_input(k)])
            .collect();
        Self {
            nx: NX,
            stages: KNOTS,
            groups,
            stage_groups,
        }
    }

    /// Number of state variables (N + 1)·nx.
    pub fn state_vars(&self) -> usize {
        (self.stages + 1) * self.nx
    }

    /// Number of input components.
    pub fn input_vars(&self) -> usize {
        self.groups.iter().map(|g| g.size).sum()
    }
}

/// A stored matrix entry: local row, local column (or input component) and its index in `nzval`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Entry {
    pub row: u32,
    pub col: u32,
    pub pos: u32,
}

/// Where every model and cost entry of a recognised problem sits, plus the derived stage data.
#[derive(Debug, Clone)]
pub(crate) struct Structure {
    pub nx: usize,
    pub stages: usize,
    /// Input components in total.
    pub nu: usize,
    /// Number of state variables (column of input component 0).
    pub sv: usize,
    pub n: usize,
    pub m: usize,
    /// Group of each input component.
    pub group_of: Vec<usize>,
    /// First stage using each group (its value is decided there).
    pub birth: Vec<usize>,
    /// Last stage at which each group must still be known (uses and cost couplings).
    pub end: Vec<usize>,
    /// Per stage: entries of −A_k (block row k+1, columns x_k).
    pub a: Vec<Vec<Entry>>,
    /// Per stage: entries of −B_k (col = input component).
    pub b: Vec<Vec<Entry>>,
    /// Per stage, the entries of −A_k and then −B_k grouped by row of x_{k+1} (each row's
    /// entries in their order in `a` and `b`): per row its start in `dynamics` (nx + 1), and
    /// per entry (position in `a_eq.nzval`, index of its variable in z).
    pub dynamics_rowptr: Vec<Vec<u32>>,
    pub dynamics: Vec<Vec<(u32, u32)>>,
    /// Per stage, the entries of −A_k grouped by column of x_k (each column's entries in their
    /// order in `a`), for the adjoint: per column its start (nx + 1), and per entry (position in
    /// `a_eq.nzval`, index in y of its row of x_{k+1}).
    pub adjoint_colptr: Vec<Vec<u32>>,
    pub adjoint: Vec<Vec<(u32, u32)>>,
    /// The entries of −B_k of every stage grouped by input component (each component's entries
    /// stage by stage, within a stage in their order in `b`), for the reduced gradient: per
    /// component its start (nu + 1), and per entry (position in `a_eq.nzval`, index in y).
    pub inputs_colptr: Vec<u32>,
    pub inputs: Vec<(u32, u32)>,
    /// Position of the +1 of state s of x_k in row block k, at k·nx + s.
    pub ident: Vec<u32>,
    /// Per knot: cost entries within x_k (row ≤ col, local).
    pub q: Vec<Vec<Entry>>,
    /// Per stage: cost entries between input components (row ≤ col), added when the later-born
    /// of the two groups is eliminated.
    pub r: Vec<Vec<Entry>>,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
}

fn structure_error(message: String) -> QpError {
    QpError::Structure {
        field: "FastQp layout",
        message,
    }
}

impl Structure {
    /// Recognises `problem` as an instance of `layout` (sizes and sparsity pattern only).
    pub fn recognise(layout: &StageLayout, problem: &QpProblem) -> Result<Self, QpError> {
        let nx = layout.nx;
        let stages = layout.stages;
        let sv = layout.state_vars();
        let nu = layout.input_vars();
        let n = sv + nu;
        let m = sv;
        if problem.num_vars() != n || problem.num_eq() != m {
            return Err(structure_error(format!(
                "expected {n} variables and {m} equality rows, got {} and {}",
                problem.num_vars(),
                problem.num_eq()
            )));
        }
        if layout.stage_groups.len() != stages {
            return Err(structure_error(format!(
                "{} stage group lists for {stages} stages",
                layout.stage_groups.len()
            )));
        }
        let mut group_of = Vec::with_capacity(nu);
        let mut next = sv;
        for (g, grp) in layout.groups.iter().enumerate() {
            if grp.column != next || grp.size == 0 {
                return Err(structure_error(format!(
                    "input group {g} must start at column {next} and be non-empty"
                )));
            }
            group_of.extend(std::iter::repeat_n(g, grp.size));
            next += grp.size;
        }
        let ng = layout.groups.len();
        let mut birth = vec![usize::MAX; ng];
        let mut last = vec![0usize; ng];
        for (k, gs) in layout.stage_groups.iter().enumerate() {
            for &g in gs {
                if g >= ng {
                    return Err(structure_error(format!("stage {k} names group {g}")));
                }
                birth[g] = birth[g].min(k);
                last[g] = last[g].max(k);
            }
        }
        if let Some(g) = birth.iter().position(|&b| b == usize::MAX) {
            return Err(structure_error(format!("input group {g} drives no stage")));
        }

        let a_eq = &problem.a_eq;
        let mut a = vec![Vec::new(); stages];
        let mut b = vec![Vec::new(); stages];
        let mut ident = vec![u32::MAX; sv];
        #[allow(clippy::needless_range_loop)]
        for col in 0..n {
            for pos in a_eq.colptr[col]..a_eq.colptr[col + 1] {
                let row = a_eq.rowval[pos];
                let (block, r) = (row / nx, row % nx);
                let entry = |c: usize| Entry {
                    row: r as u32,
                    col: c as u32,
                    pos: pos as u32,
                };
                if col < sv {
                    let (k, s) = (col / nx, col % nx);
                    if block == k && r == s {
                        ident[col] = pos as u32;
                    } else if block == k + 1 && k < stages {
                        a[k].push(entry(s));
                    } else {
                        return Err(structure_error(format!(
                            "A_eq entry ({row}, {col}) links state x_{k} to row block {block}"
                        )));
                    }
                } else {
                    let u = col - sv;
                    let g = group_of[u];
                    if block == 0 || !layout.stage_groups[block - 1].contains(&g) {
                        return Err(structure_error(format!(
                            "A_eq entry ({row}, {col}): input group {g} does not drive stage {}",
                            block as i64 - 1
                        )));
                    }
                    b[block - 1].push(entry(u));
                }
            }
        }
        if let Some(c) = ident.iter().position(|&p| p == u32::MAX) {
            return Err(structure_error(format!(
                "A_eq has no identity entry for state variable {c}"
            )));
        }

        let mut dynamics_rowptr = Vec::with_capacity(stages);
        let mut dynamics = Vec::with_capacity(stages);
        for k in 0..stages {
            let entries = a[k]
                .iter()
                .map(|e| (e.row, e.pos, (k * nx) as u32 + e.col))
                .chain(b[k].iter().map(|e| (e.row, e.pos, sv as u32 + e.col)));
            let mut by_row: Vec<_> = entries.enumerate().collect();
            by_row.sort_by_key(|&(order, (row, _, _))| (row, order));
            let mut rowptr = vec![0u32; nx + 1];
            for (_, (row, _, _)) in &by_row {
                rowptr[*row as usize + 1] += 1;
            }
            for r in 0..nx {
                rowptr[r + 1] += rowptr[r];
            }
            dynamics_rowptr.push(rowptr);
            dynamics.push(
                by_row
                    .into_iter()
                    .map(|(_, (_, pos, z))| (pos, z))
                    .collect(),
            );
        }

        // The same entries by column, for the adjoint's sums (each kept in a register).
        let group = |keys: Vec<(u32, (u32, u32))>, cols: usize| {
            let mut by_col: Vec<_> = keys.into_iter().enumerate().collect();
            by_col.sort_by_key(|&(order, (col, _))| (col, order));
            let mut colptr = vec![0u32; cols + 1];
            for (_, (col, _)) in &by_col {
                colptr[*col as usize + 1] += 1;
            }
            for c in 0..cols {
                colptr[c + 1] += colptr[c];
            }
            let entries: Vec<(u32, u32)> = by_col.into_iter().map(|(_, (_, e))| e).collect();
            (colptr, entries)
        };
        let y_of = |k: usize, e: &Entry| ((k + 1) * nx) as u32 + e.row;
        let (adjoint_colptr, adjoint): (Vec<_>, Vec<_>) = (0..stages)
            .map(|k| {
                let keys = a[k].iter().map(|e| (e.col, (e.pos, y_of(k, e))));
                group(keys.collect(), nx)
            })
            .unzip();
        let (inputs_colptr, inputs) = group(
            (0..stages)
                .flat_map(|k| b[k].iter().map(move |e| (e.col, (e.pos, y_of(k, e)))))
                .collect(),
            nu,
        );

        let p = &problem.p_upper;
        let mut q = vec![Vec::new(); stages + 1];
        let mut input_pairs = Vec::new();
        let mut end = last.clone();
        for col in 0..n {
            for pos in p.colptr[col]..p.colptr[col + 1] {
                let row = p.rowval[pos];
                if row < sv && col < sv && row / nx == col / nx {
                    q[col / nx].push(Entry {
                        row: (row % nx) as u32,
                        col: (col % nx) as u32,
                        pos: pos as u32,
                    });
                } else if row >= sv && col >= sv {
                    let (ua, ub) = (row - sv, col - sv);
                    let (ga, gb) = (group_of[ua], group_of[ub]);
                    // The earlier-born group must still be live when the later one is decided.
                    if birth[ga] < birth[gb] {
                        end[ga] = end[ga].max(birth[gb]);
                    } else if birth[gb] < birth[ga] {
                        end[gb] = end[gb].max(birth[ga]);
                    }
                    input_pairs.push((birth[ga].max(birth[gb]), ua, ub, pos));
                } else {
                    return Err(structure_error(format!(
                        "P entry ({row}, {col}) couples different knots or a state with an input"
                    )));
                }
            }
        }
        let mut r = vec![Vec::new(); stages];
        for (stage, ua, ub, pos) in input_pairs {
            r[stage].push(Entry {
                row: ua as u32,
                col: ub as u32,
                pos: pos as u32,
            });
        }
        Ok(Self {
            nx,
            stages,
            nu,
            sv,
            n,
            m,
            group_of,
            birth,
            end,
            a,
            b,
            dynamics_rowptr,
            dynamics,
            adjoint_colptr,
            adjoint,
            inputs_colptr,
            inputs,
            ident,
            q,
            r,
            p_colptr: p.colptr.clone(),
            p_rowval: p.rowval.clone(),
            a_colptr: a_eq.colptr.clone(),
            a_rowval: a_eq.rowval.clone(),
        })
    }

    /// True when `problem` has the sparsity pattern this structure was recognised from.
    pub fn matches(&self, problem: &QpProblem) -> bool {
        problem.num_vars() == self.n
            && problem.num_eq() == self.m
            && problem.p_upper.colptr == self.p_colptr
            && problem.p_upper.rowval == self.p_rowval
            && problem.a_eq.colptr == self.a_colptr
            && problem.a_eq.rowval == self.a_rowval
    }

    /// Number of stored entries of A_eq (the length its `nzval` has).
    pub fn a_entries(&self) -> usize {
        self.a_rowval.len()
    }

    /// True when input component `u` is still needed at stage k after being decided earlier.
    pub fn alive(&self, u: usize, k: usize) -> bool {
        let g = self.group_of[u];
        self.birth[g] < k && k <= self.end[g]
    }

    /// True when input component `u` is decided at stage k.
    pub fn born(&self, u: usize, k: usize) -> bool {
        self.birth[self.group_of[u]] == k
    }
}
