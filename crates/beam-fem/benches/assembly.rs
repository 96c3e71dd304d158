//! Assembly of the free-dof stiffness for problems PA (800×100, 2D) and PB (40³, 3D) of
//! paper Table 1, bottom face clamped; plus the critical-factor search on PA.

use beam_fem::{
    AxialRule, BeamModel, CriterionMode, DofMap, Material, PaperCriterion, Prescribed, assemble,
    critical_factors,
};
use criterion::{Criterion, criterion_group, criterion_main};
use lattice_mesh::{BoxSpec, Face, Lattice, generate};
use std::hint::black_box;

fn setup(dim: usize, cells: [u32; 3]) -> (Lattice, BeamModel, DofMap) {
    let lattice = generate(&BoxSpec {
        dim,
        cells,
        h: 1.0,
        disorder: 1.0,
        seed: 1,
    })
    .unwrap();
    let material = Material {
        young: 1.0,
        inertia_factor: 1.0,
        eps_cr: 1e-3,
        theta_cr: 1e-2,
        thickness: 1.0,
    };
    let model = BeamModel::new(&lattice, &material).unwrap();
    let dpp = model.dofs_per_particle();
    let face = if dim == 2 { Face::YMin } else { Face::ZMin };
    let bc: Vec<Prescribed> = lattice
        .face_particles(face)
        .into_iter()
        .flat_map(|p| {
            (0..dpp as u8).map(move |a| Prescribed {
                particle: p,
                local_dof: a,
                value: 0.0,
            })
        })
        .collect();
    let dofs = DofMap::new(lattice.len(), dim, &bc).unwrap();
    (lattice, model, dofs)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("assembly");
    g.sample_size(10);
    let (_, pa, pa_dofs) = setup(2, [800, 100, 1]);
    let intact = vec![true; pa.n_bonds()];
    g.bench_function("PA 800x100 2D", |b| {
        b.iter(|| black_box(assemble(&pa, &pa_dofs, &intact)))
    });
    let u = vec![1e-3; pa_dofs.n_free];
    let crit = PaperCriterion {
        eps_cr: 1e-3,
        theta_cr: 1e-2,
        mode: CriterionMode::Exact,
        axial: AxialRule::Paper,
    };
    g.bench_function("PA critical_factors", |b| {
        b.iter(|| black_box(critical_factors(&pa, &pa_dofs, &u, &intact, &crit)))
    });
    drop((pa, pa_dofs));
    let (_, pb, pb_dofs) = setup(3, [40, 40, 40]);
    let intact = vec![true; pb.n_bonds()];
    g.bench_function("PB 40x40x40 3D", |b| {
        b.iter(|| black_box(assemble(&pb, &pb_dofs, &intact)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
