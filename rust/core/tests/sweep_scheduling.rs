//! The rows of a batch do not depend on how its points are scheduled: the thread count, the
//! batch size, two batches sharing one pool at once, or a cancelled batch's untouched points.

use flagellum_core::points::{run_point_columns, ColumnData, Override, OverrideValues, PointColumns};
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

const N: usize = 60;

/// Rates 3…20 rad/s and stiffness ×0.25…4 (points of uneven cost), held body.
fn design(start: usize, stop: usize) -> Vec<Override> {
    let omega: Vec<f64> = (start..stop).map(|i| 3.0 + 17.0 * (i % 20) as f64 / 19.0).collect();
    let stiffness: Vec<f64> = (start..stop).map(|i| [0.25, 1.0, 4.0][i / 20]).collect();
    vec![
        Override { path: "drive.omega".into(), values: OverrideValues::Float(omega) },
        Override { path: "tail.stiffness_scale".into(), values: OverrideValues::Float(stiffness) },
    ]
}

fn batch(start: usize, stop: usize, threads: usize, cancel: &Arc<AtomicBool>) -> (PointColumns, usize) {
    let base = flagellum_core::preset("thesis-flex").unwrap().to_json();
    let progress = AtomicUsize::new(0);
    let columns =
        run_point_columns("steady", 0, &base, stop - start, &design(start, stop), &[], threads, cancel, &progress)
            .unwrap();
    (columns, progress.into_inner())
}

/// Every row but its wall time, as text (a float's `Debug` is its exact value).
fn rows(c: &PointColumns) -> Vec<String> {
    (0..c.len())
        .map(|i| {
            let outputs: Vec<String> = c
                .outputs
                .iter()
                .map(|(column, data)| {
                    let value = match data {
                        ColumnData::Float(v) => format!("{:?}", v[i]),
                        ColumnData::Bool(v) => format!("{:?}", v[i]),
                        ColumnData::Int(v) => format!("{:?}", v[i]),
                        ColumnData::FloatList(v) => format!("{:?}", v[i]),
                    };
                    format!("{}={value}", column.name)
                })
                .collect();
            format!(
                "{} {} {:?} {:?} {}",
                outputs.join(" "),
                c.status[i],
                c.message[i],
                c.within_validity[i],
                c.model_level[i]
            )
        })
        .collect()
}

#[test]
fn thread_count_and_batch_size_do_not_change_a_row() {
    let cancel = Arc::new(AtomicBool::new(false));
    let (reference, progress) = batch(0, N, 1, &cancel);
    assert_eq!(progress, N);
    let expected = rows(&reference);
    assert!(reference.status.iter().all(|s| *s == "ok"), "{:?}", reference.status);
    // the designs differ: a row in another's place would show
    let mut distinct = expected.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), N);
    for threads in [2, 3] {
        let (c, progress) = batch(0, N, threads, &cancel);
        assert_eq!(progress, N);
        assert_eq!(rows(&c), expected, "{threads} threads");
    }
    for size in [1, 7, 32] {
        let mut joined = Vec::new();
        let mut start = 0;
        while start < N {
            let stop = (start + size).min(N);
            joined.extend(rows(&batch(start, stop, 2, &cancel).0));
            start = stop;
        }
        assert_eq!(joined, expected, "batches of {size}");
    }
}

#[test]
fn batches_sharing_a_pool_at_once_equal_each_alone() {
    let cancel = Arc::new(AtomicBool::new(false));
    let alone: Vec<Vec<String>> = [(0, 25), (25, N)].iter().map(|&(a, b)| rows(&batch(a, b, 2, &cancel).0)).collect();
    let together: Vec<Vec<String>> = std::thread::scope(|s| {
        let handles: Vec<_> = [(0, 25), (25, N), (0, 25)]
            .iter()
            .map(|&(a, b)| {
                let cancel = cancel.clone();
                s.spawn(move || rows(&batch(a, b, 2, &cancel).0))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(together[0], alone[0]);
    assert_eq!(together[1], alone[1]);
    assert_eq!(together[2], alone[0]);
}

#[test]
fn a_cancelled_batch_returns_every_row_cancelled() {
    let cancel = Arc::new(AtomicBool::new(true));
    let (c, progress) = batch(0, N, 2, &cancel);
    assert_eq!(progress, N);
    assert_eq!(c.len(), N);
    assert!(c.status.iter().all(|s| *s == "cancelled"), "{:?}", c.status);
    assert!(c.within_validity.iter().all(Option::is_none));
    let (empty, progress) = batch(0, 0, 2, &Arc::new(AtomicBool::new(false)));
    assert_eq!((empty.len(), progress), (0, 0));
}
