//! Criterion: one whole small frame of the shipped Cornell box (128x128, 4 spp, max_depth 7),
//! reported as samples/s. Run: cargo bench --bench frame
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::Path;
use wavepath::{load_scene, render, Overrides, RenderOptions};

fn frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("frame");
    group.sample_size(10);
    for threads in [1usize, 2] {
        let o = Overrides {
            spp: Some(4),
            width: Some(128),
            height: Some(128),
            ..Default::default()
        };
        let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).expect("scene");
        group.throughput(Throughput::Elements(128 * 128 * 4));
        group.bench_function(format!("cornell-box 128x128x4spp {threads}t"), |b| {
            b.iter(|| {
                let opts = RenderOptions {
                    threads,
                    ..Default::default()
                };
                std::hint::black_box(render(&scene, &opts).film.samples())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
