//! [`GpuOptions`]: every choice of the wgpu backends in one value, filled once at the edge
//! (the CLI: its flags over the `EGI_GPU_*` environment variables, [`GpuOptions::from_vars`])
//! and handed down to [`super::GpuContext::new`], [`super::GpuBatch::new`] and
//! [`crate::gpu_backend::GpuBackend::new`]. The library never reads the environment.

use super::{AdapterKind, AdapterPreference, DispatchPlan, LayoutPreference, PrecisionPreference};

/// The environment variables [`GpuOptions::from_vars`] reads, with what each sets.
pub const GPU_ENV_VARS: [(&str, &str); 5] = [
    ("EGI_GPU_ADAPTER", "auto | hardware | software"),
    ("EGI_GPU_PRECISION", "auto | f64 | f32"),
    ("EGI_GPU_LAYOUT", "auto | invocation | workgroup"),
    ("EGI_GPU_WORKGROUP", "invocations per workgroup of the invocation layout"),
    ("EGI_GPU_WG_THREADS", "threads per instance of the workgroup layout (36 to the adapter's limit)"),
];

/// The wgpu backends' options. `Default` is auto everywhere and the adapter's dispatch plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct GpuOptions {
    /// Which adapters may be opened (`EGI_GPU_ADAPTER`).
    pub adapter: AdapterPreference,
    /// Kernel precision (`EGI_GPU_PRECISION`).
    pub precision: PrecisionPreference,
    /// Filter layout (`EGI_GPU_LAYOUT`).
    pub layout: LayoutPreference,
    /// Invocations (instances) per workgroup of the invocation-per-instance layout; None: the
    /// adapter's plan, 64 (`EGI_GPU_WORKGROUP`).
    pub workgroup_size: Option<u32>,
    /// Threads per instance of the workgroup-per-instance layout; None: the adapter's plan,
    /// 36 (`EGI_GPU_WG_THREADS`).
    pub threads_per_instance: Option<u32>,
}

impl GpuOptions {
    /// From variables looked up by `var` (the caller's environment: `|k| std::env::var(k).ok()`),
    /// unset or empty ones leaving the default. A value that does not parse is an error naming
    /// the variable.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        fn get<T: std::str::FromStr<Err = String>>(
            var: &impl Fn(&str) -> Option<String>,
            name: &str,
        ) -> Result<Option<T>, String> {
            match var(name).filter(|v| !v.trim().is_empty()) {
                None => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|e| format!("{name}={v}: {e}")),
            }
        }
        let count = |v: &str| -> Result<u32, String> {
            v.parse::<u32>().ok().filter(|n| *n > 0).ok_or_else(|| format!("expected a positive integer, got {v:?}"))
        };
        let count_of = |name: &str| -> Result<Option<u32>, String> {
            match var(name).filter(|v| !v.trim().is_empty()) {
                None => Ok(None),
                Some(v) => count(v.trim()).map(Some).map_err(|e| format!("{name}: {e}")),
            }
        };
        Ok(GpuOptions {
            adapter: get(&var, "EGI_GPU_ADAPTER")?.unwrap_or_default(),
            precision: get(&var, "EGI_GPU_PRECISION")?.unwrap_or_default(),
            layout: get(&var, "EGI_GPU_LAYOUT")?.unwrap_or_default(),
            workgroup_size: count_of("EGI_GPU_WORKGROUP")?,
            threads_per_instance: count_of("EGI_GPU_WG_THREADS")?,
        })
    }

    /// The same options on another adapter preference (e.g. `--backend software`).
    pub fn on(self, adapter: AdapterPreference) -> Self {
        GpuOptions { adapter, ..self }
    }

    /// The dispatch plan of an adapter of `kind` with this workgroup size and thread count.
    pub fn plan_for(&self, kind: AdapterKind) -> DispatchPlan {
        let mut plan = DispatchPlan::for_adapter(kind);
        if let Some(w) = self.workgroup_size {
            plan.workgroup_size = w;
        }
        if let Some(t) = self.threads_per_instance {
            plan.threads_per_instance = t;
        }
        plan
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn from(pairs: &[(&str, &str)]) -> Result<GpuOptions, String> {
        let m: HashMap<String, String> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        GpuOptions::from_vars(|k| m.get(k).cloned())
    }

    #[test]
    fn options_from_variables() {
        assert_eq!(from(&[]).unwrap(), GpuOptions::default());
        assert_eq!(from(&[("EGI_GPU_ADAPTER", "")]).unwrap(), GpuOptions::default());
        let o = from(&[
            ("EGI_GPU_ADAPTER", "lavapipe"),
            ("EGI_GPU_PRECISION", "f32"),
            ("EGI_GPU_LAYOUT", "workgroup"),
            ("EGI_GPU_WORKGROUP", "32"),
            ("EGI_GPU_WG_THREADS", "30"),
        ])
        .unwrap();
        assert_eq!(o.adapter, AdapterPreference::Software);
        assert_eq!(o.precision, PrecisionPreference::F32);
        assert_eq!(o.layout, LayoutPreference::Workgroup);
        assert_eq!((o.workgroup_size, o.threads_per_instance), (Some(32), Some(30)));
        let p = o.plan_for(AdapterKind::Hardware);
        assert_eq!((p.workgroup_size, p.threads_per_instance), (32, 30));
        assert_eq!(
            GpuOptions::default().plan_for(AdapterKind::Software),
            DispatchPlan::for_adapter(AdapterKind::Software)
        );
        let e = from(&[("EGI_GPU_PRECISION", "f16")]).unwrap_err();
        assert!(e.contains("EGI_GPU_PRECISION"), "{e}");
        let e = from(&[("EGI_GPU_WORKGROUP", "0")]).unwrap_err();
        assert!(e.contains("EGI_GPU_WORKGROUP"), "{e}");
    }
}
