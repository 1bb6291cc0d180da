//! Mechanization-only runner: N instances integrate the same IMU increments on the GPU
//! (`mech_kernel.wgsl`, or `mech_kernel_f32.wgsl` on an F32 context), to check `mech.wgsl` /
//! `mech_f32.wgsl` against `egi_kernels::mech::Mechanizer::step`.

use bytemuck::{Pod, Zeroable};
use egi_kernels::gpu_layout::{shader, GpuImu, GpuNav, GpuNavF32, ToF32};

use super::{GpuContext, GpuError, Precision};

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MechDispatch {
    first_sample: u32,
    n_samples: u32,
    n_instances: u32,
    /// bits of 1.0f32 (`df_one` of the f32 kernel; unused by the f64 one)
    one_bits: u32,
}

/// Compiled once, reused for any number of runs.
pub struct GpuMechanizer {
    pipeline: wgpu::ComputePipeline,
}

impl GpuMechanizer {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let mut p = match ctx.precision {
            Precision::F64 => ctx.compute_pipelines("mech_kernel", &shader::mech_module(), &["mech_run"])?,
            Precision::F32 => ctx.compute_pipelines("mech_kernel_f32", &shader::mech_module_f32(), &["mech_run"])?,
        };
        Ok(GpuMechanizer { pipeline: p.remove(0) })
    }

    /// Integrate samples 1..imu.len() (dt from consecutive stamps) for every instance,
    /// `steps_per_dispatch` samples per dispatch. Returns the final states.
    pub fn run(
        &self,
        ctx: &GpuContext,
        navs: &[GpuNav],
        imu: &[GpuImu],
        steps_per_dispatch: u32,
    ) -> Result<Vec<GpuNav>, GpuError> {
        let batch = format!("mech ({} instances × {} samples)", navs.len(), imu.len());
        let t0 = egi_kernels::gpu_layout::time_unit_for(imu.iter().map(|s| s.t_s.abs()).fold(0.0, f64::max) + 1.0);
        let (nav_bytes, imu_bytes): (Vec<u8>, Vec<u8>) = match ctx.precision {
            Precision::F64 => (bytemuck::cast_slice(navs).to_vec(), bytemuck::cast_slice(imu).to_vec()),
            Precision::F32 => {
                let n: Vec<_> = navs.iter().map(|x| x.to_f32(t0)).collect();
                let i: Vec<_> = imu.iter().map(|x| x.to_f32(t0)).collect();
                (bytemuck::cast_slice(&n).to_vec(), bytemuck::cast_slice(&i).to_vec())
            }
        };
        let nav_buf = ctx.storage_init("mech_nav", &nav_bytes, true);
        let imu_buf = ctx.storage_init("mech_imu", &imu_bytes, false);
        let n_disp = (imu.len() as u32).div_ceil(steps_per_dispatch.max(1));
        // one uniform buffer per dispatch, all in one submission
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let layout = self.pipeline.get_bind_group_layout(0);
        let mut keep = vec![];
        for d in 0..n_disp {
            let u = MechDispatch {
                first_sample: d * steps_per_dispatch,
                n_samples: steps_per_dispatch.min(imu.len() as u32 - d * steps_per_dispatch),
                n_instances: navs.len() as u32,
                one_bits: 1.0f32.to_bits(),
            };
            let ubuf = ctx.uniform("mech_dispatch", bytemuck::bytes_of(&u));
            let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("mech"),
                layout: &layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: ubuf.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: imu_buf.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: nav_buf.as_entire_binding() },
                ],
            });
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bg, &[]);
                pass.dispatch_workgroups((navs.len() as u32).div_ceil(64), 1, 1);
            }
            keep.push(ubuf);
        }
        ctx.queue.submit([enc.finish()]);
        match ctx.precision {
            Precision::F64 => ctx.read_pod(&batch, &nav_buf, navs.len()),
            Precision::F32 => {
                let v: Vec<GpuNavF32> = ctx.read_pod(&batch, &nav_buf, navs.len())?;
                Ok(v.iter().map(|x| x.to_f64()).collect())
            }
        }
    }
}
