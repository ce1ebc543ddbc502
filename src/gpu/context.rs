use super::retire::Shared;
use super::store::Store;
use super::{check, GpuError, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::ffi::{c_void, CStr, CString};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// How to create a [`Context`].
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` with synchronization validation.
    pub validate: bool,
    /// Device by index (as listed by `devices`) or name substring; `None`
    /// prefers a real GPU and falls back to a CPU device such as lavapipe.
    pub device: Option<String>,
    /// The display a window will present to: adds the surface extensions
    /// to the instance and `VK_KHR_swapchain` to the device.
    pub presentation: Option<raw_window_handle::RawDisplayHandle>,
    /// Leave `shaderInt64` off as a device without it would (tests of the
    /// fallbacks).
    pub no_int64: bool,
    /// Lower the device's maxStorageBufferRange to this (tests of what
    /// larger frames do on a device with the limit).
    pub storage_range_cap: Option<u32>,
    /// The longest wait for one submission before the device is given up
    /// as hung ([`GpuError::Hung`]); `None` waits for ever.
    pub gpu_timeout: Option<std::time::Duration>,
}

/// What the program needs to know about the chosen device.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub device_type: String,
    pub api_version: String,
    pub driver: String,
    pub is_cpu: bool,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    pub timestamps: bool,
    /// VK_EXT_calibrated_timestamps with the device's clock: GPU times can
    /// be placed on the CPU's timeline (the live trace).
    pub calibrated_timestamps: bool,
    pub max_texel_buffer_elements: u32,
    pub max_storage_buffer_range: u32,
    pub max_image_dimension_2d: u32,
    pub wide_lines: bool,
    pub line_width_range: [f32; 2],
    pub fill_mode_non_solid: bool,
    pub storage_image_write_without_format: bool,
    /// 64-bit integers in shaders (the compute-buffer path stores 8 pixels
    /// per store with them).
    pub shader_int64: bool,
}

/// Counts of validation messages seen so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ValidationReport {
    pub errors: u32,
    pub warnings: u32,
}

impl ValidationReport {
    pub fn total(&self) -> u32 {
        self.errors + self.warnings
    }
}

#[derive(Default)]
struct Counter {
    errors: AtomicU32,
    warnings: AtomicU32,
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _ty: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: `user` is the `Counter` boxed in the Context, which outlives the
    // messenger; `data` is valid for the duration of the call.
    let counter = unsafe { &*(user as *const Counter) };
    let message = unsafe {
        let d = &*data;
        if d.p_message.is_null() {
            "(no message)".into()
        } else {
            CStr::from_ptr(d.p_message).to_string_lossy()
        }
    };
    let label = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        counter.errors.fetch_add(1, Ordering::Relaxed);
        "error"
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        counter.warnings.fetch_add(1, Ordering::Relaxed);
        "warning"
    } else {
        return vk::FALSE;
    };
    eprintln!("[vulkan {label}] {message}");
    vk::FALSE
}

/// Instance, device, queue and allocator: the root owner of all Vulkan state.
pub struct Context {
    pub(crate) entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    messenger: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) debug_device: Option<ash::ext::debug_utils::Device>,
    /// Reads the device's timestamp clock (where calibrateable).
    calibration: Option<ash::ext::calibrated_timestamps::Device>,
    counter: Box<Counter>,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    /// Device, allocator and the release queue, shared with every object.
    pub(crate) shared: Arc<Shared>,
    pub(crate) command_pool: vk::CommandPool,
    pub(crate) nearest_sampler: vk::Sampler,
    info: DeviceInfo,
    validating: bool,
    /// `ContextOptions::gpu_timeout` in ns (u64::MAX: none).
    pub(crate) timeout_ns: u64,
    /// Pipelines and layouts shared by every chain and pass (`store`).
    pub(crate) store: Store,
}

/// A device as listed by `npr-ar devices`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ListedDevice {
    pub info: DeviceInfo,
    pub usable: bool,
    pub why_not: Option<String>,
}

fn type_name(t: vk::PhysicalDeviceType) -> &'static str {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
        vk::PhysicalDeviceType::CPU => "CPU",
        _ => "other",
    }
}

fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

struct Candidate {
    physical: vk::PhysicalDevice,
    info: DeviceInfo,
    queue_family: Option<u32>,
    why_not: Option<String>,
    maintenance4: bool,
    rank: u32,
}

fn describe(
    entry: &ash::Entry,
    instance: &ash::Instance,
    index: usize,
    physical: vk::PhysicalDevice,
) -> Candidate {
    // SAFETY: `physical` comes from this instance's enumeration.
    let (props, features, families) = unsafe {
        (
            instance.get_physical_device_properties(physical),
            instance.get_physical_device_features(physical),
            instance.get_physical_device_queue_family_properties(physical),
        )
    };
    let mut f13 = vk::PhysicalDeviceVulkan13Features::default();
    let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f13);
    // SAFETY: as above; the chain lives on the stack for the call.
    unsafe { instance.get_physical_device_features2(physical, &mut f2) };
    let name = props
        .device_name_as_c_str()
        .map(|c| c.to_string_lossy().into_owned())
        .unwrap_or_else(|_| "?".into());
    let v = props.api_version;
    let queue_family = families.iter().enumerate().find_map(|(i, f)| {
        f.queue_flags
            .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
            .then_some(i as u32)
    });
    let timestamps = queue_family
        .map(|q| families[q as usize].timestamp_valid_bits > 0)
        .unwrap_or(false);
    let mut why = Vec::new();
    if vk::api_version_minor(v) < 3 && vk::api_version_major(v) == 1 {
        why.push("needs Vulkan 1.3");
    }
    if queue_family.is_none() {
        why.push("no graphics+compute queue");
    }
    if f13.synchronization2 == 0 || f13.dynamic_rendering == 0 {
        why.push("needs synchronization2 and dynamicRendering");
    }
    if features.shader_storage_image_write_without_format == 0 {
        why.push("needs shaderStorageImageWriteWithoutFormat");
    }
    let info = DeviceInfo {
        index,
        name,
        device_type: type_name(props.device_type).into(),
        api_version: format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        ),
        driver: format!("{:#x}", props.driver_version),
        is_cpu: props.device_type == vk::PhysicalDeviceType::CPU,
        timestamp_period_ns: props.limits.timestamp_period,
        timestamps,
        calibrated_timestamps: timestamps && device_clock_calibrateable(entry, instance, physical),
        max_texel_buffer_elements: props.limits.max_texel_buffer_elements,
        max_storage_buffer_range: props.limits.max_storage_buffer_range,
        max_image_dimension_2d: props.limits.max_image_dimension2_d,
        wide_lines: features.wide_lines != 0,
        line_width_range: props.limits.line_width_range,
        fill_mode_non_solid: features.fill_mode_non_solid != 0,
        storage_image_write_without_format: features.shader_storage_image_write_without_format != 0,
        shader_int64: features.shader_int64 != 0,
    };
    Candidate {
        physical,
        info,
        queue_family,
        why_not: (!why.is_empty()).then(|| why.join(", ")),
        maintenance4: f13.maintenance4 != 0,
        rank: type_rank(props.device_type),
    }
}

/// Whether VK_EXT_calibrated_timestamps is there and lists the device's
/// own clock among its domains.
fn device_clock_calibrateable(
    entry: &ash::Entry,
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
) -> bool {
    let name = ash::ext::calibrated_timestamps::NAME;
    // SAFETY: plain queries on a physical device of this instance.
    let has = unsafe { instance.enumerate_device_extension_properties(physical) }
        .map(|exts| exts.iter().any(|e| e.extension_name_as_c_str() == Ok(name)))
        .unwrap_or(false);
    if !has {
        return false;
    }
    let loader = ash::ext::calibrated_timestamps::Instance::new(entry, instance);
    // SAFETY: as above.
    unsafe { loader.get_physical_device_calibrateable_time_domains(physical) }
        .is_ok_and(|d| d.contains(&vk::TimeDomainEXT::DEVICE))
}

fn load_entry() -> Result<ash::Entry> {
    // SAFETY: loading the system Vulkan loader; it stays loaded while Entry lives.
    unsafe { ash::Entry::load() }.map_err(|e| GpuError::Loader(e.to_string()))
}

fn has_layer(entry: &ash::Entry, name: &CStr) -> bool {
    // SAFETY: plain query.
    unsafe { entry.enumerate_instance_layer_properties() }
        .map(|layers| layers.iter().any(|l| l.layer_name_as_c_str() == Ok(name)))
        .unwrap_or(false)
}

fn has_instance_extension(entry: &ash::Entry, name: &CStr) -> bool {
    // SAFETY: plain query.
    unsafe { entry.enumerate_instance_extension_properties(None) }
        .map(|exts| exts.iter().any(|e| e.extension_name_as_c_str() == Ok(name)))
        .unwrap_or(false)
}

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Lists every Vulkan device with whether we can use it (no validation).
pub fn list_devices() -> Result<Vec<ListedDevice>> {
    let entry = load_entry()?;
    let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
    let ci = vk::InstanceCreateInfo::default().application_info(&app);
    // SAFETY: valid create info; the instance is destroyed below.
    let instance = check("vkCreateInstance", unsafe {
        entry.create_instance(&ci, None)
    })?;
    // SAFETY: instance is valid.
    let physicals = unsafe { instance.enumerate_physical_devices() };
    let out = physicals.map(|p| {
        p.into_iter()
            .enumerate()
            .map(|(i, p)| {
                let c = describe(&entry, &instance, i, p);
                ListedDevice {
                    info: c.info,
                    usable: c.why_not.is_none(),
                    why_not: c.why_not,
                }
            })
            .collect()
    });
    // SAFETY: nothing was created from the instance.
    unsafe { instance.destroy_instance(None) };
    check("vkEnumeratePhysicalDevices", out)
}

impl Context {
    pub fn new(options: &ContextOptions) -> Result<Context> {
        let entry = load_entry()?;
        // Tests set NPR_VALIDATE=1 so that any context they create validates.
        let validate =
            options.validate || std::env::var_os("NPR_VALIDATE").is_some_and(|v| v == "1");
        if validate && !has_layer(&entry, VALIDATION_LAYER) {
            return Err(GpuError::NoValidationLayer);
        }
        let debug_utils = has_instance_extension(&entry, ash::ext::debug_utils::NAME);
        let counter = Box::<Counter>::default();

        let app_name = CString::new("npr-ar").unwrap();
        let app = vk::ApplicationInfo::default()
            .application_name(&app_name)
            .api_version(vk::API_VERSION_1_3);
        let layers = if validate {
            vec![VALIDATION_LAYER.as_ptr()]
        } else {
            vec![]
        };
        let mut extensions = Vec::new();
        if debug_utils {
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        if validate {
            extensions.push(ash::ext::validation_features::NAME.as_ptr());
        }
        if let Some(display) = options.presentation {
            let needed = ash_window::enumerate_required_extensions(display).map_err(|e| {
                GpuError::Unsupported(format!("no Vulkan surface for this display: {e}"))
            })?;
            extensions.extend_from_slice(needed);
        }
        let enabled = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled);
        // A builder, because the instance chain takes one copy (its pNext is
        // rewritten) and the persistent messenger needs a clean one.
        let messenger_info = || {
            vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                        | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(debug_callback))
                .user_data(&*counter as *const Counter as *mut c_void)
        };
        let mut messenger_ci = messenger_info();
        let mut ci = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if validate {
            // Chained so that instance creation and destruction are validated too.
            ci = ci.push_next(&mut features).push_next(&mut messenger_ci);
        }
        // SAFETY: all pointers in `ci` live until the call returns.
        let instance = check("vkCreateInstance", unsafe {
            entry.create_instance(&ci, None)
        })?;
        let mut ctx_parts = Partial {
            instance: Some(instance),
            messenger: None,
            device: None,
            command_pool: vk::CommandPool::null(),
        };
        let instance = ctx_parts.instance.as_ref().unwrap();
        if validate && debug_utils {
            let loader = ash::ext::debug_utils::Instance::new(&entry, instance);
            // SAFETY: the callback's user data (counter) outlives the messenger.
            let m = check("vkCreateDebugUtilsMessengerEXT", unsafe {
                loader.create_debug_utils_messenger(&messenger_info(), None)
            })?;
            ctx_parts.messenger = Some((loader, m));
        }

        // SAFETY: instance is valid.
        let physicals = check("vkEnumeratePhysicalDevices", unsafe {
            instance.enumerate_physical_devices()
        })?;
        let candidates: Vec<Candidate> = physicals
            .iter()
            .enumerate()
            .map(|(i, p)| describe(&entry, instance, i, *p))
            .collect();
        let chosen = choose(&candidates, options.device.as_deref())?;
        let queue_family = chosen.queue_family.unwrap();
        let mut info = chosen.info.clone();
        info.shader_int64 &= !options.no_int64;
        if let Some(cap) = options.storage_range_cap {
            info.max_storage_buffer_range = info.max_storage_buffer_range.min(cap);
        }

        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let base = vk::PhysicalDeviceFeatures::default()
            .shader_storage_image_write_without_format(true)
            .shader_int64(info.shader_int64)
            .fill_mode_non_solid(info.fill_mode_non_solid)
            .wide_lines(info.wide_lines);
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
            .synchronization2(true)
            .dynamic_rendering(true)
            .maintenance4(chosen.maintenance4);
        let mut f2 = vk::PhysicalDeviceFeatures2::default()
            .features(base)
            .push_next(&mut f13);
        let mut device_extensions = if options.presentation.is_some() {
            vec![ash::khr::swapchain::NAME.as_ptr()]
        } else {
            vec![]
        };
        if info.calibrated_timestamps {
            device_extensions.push(ash::ext::calibrated_timestamps::NAME.as_ptr());
        }
        let dci = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_extension_names(&device_extensions)
            .push_next(&mut f2);
        // SAFETY: the physical device belongs to this instance; features were queried.
        let device = check("vkCreateDevice", unsafe {
            instance.create_device(chosen.physical, &dci, None)
        })?;
        // From here an error must destroy the device before the instance.
        ctx_parts.device = Some(device.clone());
        // SAFETY: family and index exist (one queue requested).
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let debug_device =
            debug_utils.then(|| ash::ext::debug_utils::Device::new(instance, &device));
        let calibration = info
            .calibrated_timestamps
            .then(|| ash::ext::calibrated_timestamps::Device::new(instance, &device));

        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: chosen.physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|source| GpuError::Allocation {
            name: "allocator".into(),
            source,
        })?;

        let pool_ci = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device.
        let command_pool = check("vkCreateCommandPool", unsafe {
            device.create_command_pool(&pool_ci, None)
        })?;
        ctx_parts.command_pool = command_pool;
        let sampler_ci = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::NEAREST)
            .min_filter(vk::Filter::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .unnormalized_coordinates(false);
        // SAFETY: valid device.
        let nearest_sampler = check("vkCreateSampler", unsafe {
            device.create_sampler(&sampler_ci, None)
        })?;

        // Complete: the context owns everything from here on.
        ctx_parts.device = None;
        ctx_parts.command_pool = vk::CommandPool::null();
        let shared = Arc::new(Shared::new(device.clone(), queue, command_pool, allocator));
        let ctx = Context {
            entry,
            instance: ctx_parts.instance.take().unwrap(),
            messenger: ctx_parts.messenger.take(),
            debug_device,
            calibration,
            counter,
            physical: chosen.physical,
            device,
            queue,
            queue_family,
            shared,
            command_pool,
            nearest_sampler,
            info,
            validating: validate,
            timeout_ns: options
                .gpu_timeout
                .map_or(u64::MAX, |t| t.as_nanos().min(u64::MAX as u128 - 1) as u64),
            store: Store::new(),
        };
        ctx.name(ctx.queue, "main queue");
        ctx.name(ctx.command_pool, "main command pool");
        ctx.name(ctx.nearest_sampler, "nearest clamp sampler");
        Ok(ctx)
    }

    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// The device's timestamp clock now, in ms (the unit of the frame
    /// loop's times), and the CPU's instant it was read at: None without
    /// calibrated timestamps. The instant is the middle of the call, off by
    /// at most half its duration (microseconds). Allocates nothing, so the
    /// render thread may call it every frame.
    pub fn gpu_clock_now(&self) -> Option<(f64, Instant)> {
        let c = self.calibration.as_ref()?;
        let info =
            [vk::CalibratedTimestampInfoEXT::default().time_domain(vk::TimeDomainEXT::DEVICE)];
        let (mut tick, mut deviation) = ([0u64; 1], 0u64);
        let before = Instant::now();
        // SAFETY: the extension is enabled on this device; the arrays hold
        // one entry each, as `info` asks for (ash's wrapper would allocate).
        let r = unsafe {
            (c.fp().get_calibrated_timestamps_ext)(
                self.device.handle(),
                1,
                info.as_ptr(),
                tick.as_mut_ptr(),
                &mut deviation,
            )
        };
        let after = Instant::now();
        if r != vk::Result::SUCCESS {
            return None;
        }
        let ms = tick[0] as f64 * self.info.timestamp_period_ns as f64 / 1e6;
        Some((ms, before + (after - before) / 2))
    }

    /// The one queue family used (graphics + compute + transfer).
    pub fn queue_family(&self) -> u32 {
        self.queue_family
    }

    pub fn validating(&self) -> bool {
        self.validating
    }

    /// Validation messages seen so far (zero when validation is off).
    pub fn validation_report(&self) -> ValidationReport {
        ValidationReport {
            errors: self.counter.errors.load(Ordering::Relaxed),
            warnings: self.counter.warnings.load(Ordering::Relaxed),
        }
    }

    /// Gives a Vulkan object a debug name (shown by validation and tools).
    pub fn name<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(d) = &self.debug_device else { return };
        let Ok(cname) = CString::new(name) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&cname);
        // SAFETY: the handle belongs to this device; naming failure is harmless.
        let _ = unsafe { d.set_debug_utils_object_name(&info) };
    }

    /// Waits until the device is idle (before destroying in-flight objects):
    /// for every submission's fence within the timeout, then for the rest.
    pub fn wait_idle(&self) -> Result<()> {
        self.wait_submitted()?;
        // SAFETY: valid device.
        check("vkDeviceWaitIdle", unsafe {
            self.device.device_wait_idle()
        })
    }

    /// Waits for every submission made so far, within the timeout.
    pub(crate) fn wait_submitted(&self) -> Result<()> {
        self.hung_check()?;
        let Some(fence) = self.shared.last_pending_fence() else {
            return Ok(());
        };
        // SAFETY: a pending fence belongs to a live stream of this device; it
        // is only waited on here, not reset.
        let waited = unsafe { self.device.wait_for_fences(&[fence], true, self.timeout_ns) };
        self.timed("vkWaitForFences", waited)
    }

    /// A wait's result; a timeout marks the device hung.
    pub(crate) fn timed(&self, call: &'static str, r: ash::prelude::VkResult<()>) -> Result<()> {
        if r == Err(vk::Result::TIMEOUT) {
            self.shared.mark_hung();
            return Err(self.hung_error());
        }
        check(call, r)
    }

    fn hung_error(&self) -> GpuError {
        GpuError::Hung(self.timeout_ns as f64 * 1e-9)
    }

    /// Errs once a wait has timed out: nothing more is submitted or waited on.
    pub(crate) fn hung_check(&self) -> Result<()> {
        if self.shared.hung() {
            return Err(self.hung_error());
        }
        Ok(())
    }

    /// Dropped objects not destroyed yet: a submission made before their
    /// drop has not been seen finished.
    pub fn pending_releases(&self) -> usize {
        self.shared.waiting()
    }

    /// Live GPU allocations (a leak once every owner has destroyed its objects).
    pub fn live_allocations(&self) -> usize {
        let guard = self
            .shared
            .allocator
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        guard
            .as_ref()
            .map_or(0, |a| a.generate_report().allocations.len())
    }

    /// Tears everything down and returns the final validation report and the
    /// number of leaked allocations; dropping does the same silently.
    pub fn finish(mut self) -> (ValidationReport, usize) {
        let leaks = self.teardown();
        (self.validation_report(), leaks)
    }

    /// [`Context::finish`] for callers that fail on any validation message
    /// or leak (the CLI, the tests): prints the validation count when
    /// validating and turns a message or a leak into an error.
    pub fn finish_checked(self) -> Result<()> {
        let validating = self.validating();
        let (report, leaks) = self.finish();
        if validating {
            eprintln!(
                "validation: {} errors, {} warnings (VK_LAYER_KHRONOS_validation with synchronization validation)",
                report.errors, report.warnings
            );
        }
        if leaks > 0 {
            return Err(super::GpuError::Teardown(format!(
                "{leaks} GPU allocations were leaked"
            )));
        }
        if report.total() > 0 {
            return Err(super::GpuError::Teardown(format!(
                "validation reported {} errors and {} warnings",
                report.errors, report.warnings
            )));
        }
        Ok(())
    }

    fn teardown(&mut self) -> usize {
        if self.command_pool == vk::CommandPool::null() {
            return 0;
        }
        // What only the store holds goes the way of every dropped object.
        self.store.clear();
        if self.shared.hung() {
            // The device still runs a submission: destroying what it uses,
            // or waiting for it, is not possible. Everything is left to the
            // process's exit, allocator and its memory included.
            self.command_pool = vk::CommandPool::null();
            if let Some(a) = self
                .shared
                .allocator
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
            {
                std::mem::forget(a);
            }
            return 0;
        }
        // SAFETY: we own every object destroyed here; waiting idle first means
        // the GPU no longer uses them.
        unsafe {
            let _ = self.device.device_wait_idle();
            // Dropped objects first: they are not leaks.
            self.shared.close();
            let leaks = self.live_allocations();
            if let Some(a) = self
                .shared
                .allocator
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .as_ref()
            {
                for leak in a.generate_report().allocations {
                    eprintln!(
                        "npr-ar: leaked GPU allocation '{}' ({} bytes)",
                        leak.name, leak.size
                    );
                }
            }
            // The allocator frees its memory blocks; it must go before the device.
            self.shared
                .allocator
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take();
            self.device.destroy_sampler(self.nearest_sampler, None);
            self.device.destroy_command_pool(self.command_pool, None);
            self.command_pool = vk::CommandPool::null();
            self.device.destroy_device(None);
            if let Some((loader, m)) = self.messenger.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
            leaks
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        self.teardown();
    }
}

/// Owns what `Context::new` has made so far, so an error at any step
/// destroys it in reverse order (the device before the instance under it).
struct Partial {
    instance: Option<ash::Instance>,
    messenger: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    device: Option<ash::Device>,
    command_pool: vk::CommandPool,
}

impl Drop for Partial {
    fn drop(&mut self) {
        // SAFETY: only reached on an error path: nothing was submitted, and
        // each object here was made by the one after it.
        unsafe {
            if let Some(d) = self.device.take() {
                if self.command_pool != vk::CommandPool::null() {
                    d.destroy_command_pool(self.command_pool, None);
                }
                d.destroy_device(None);
            }
            if let Some((loader, m)) = self.messenger.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            if let Some(i) = self.instance.take() {
                i.destroy_instance(None);
            }
        }
    }
}

fn choose<'a>(candidates: &'a [Candidate], wanted: Option<&str>) -> Result<&'a Candidate> {
    if candidates.is_empty() {
        return Err(GpuError::NoDevice(
            "the Vulkan loader found no device; install mesa-vulkan-drivers for lavapipe".into(),
        ));
    }
    let pick = match wanted {
        Some(w) => {
            let found = match w.parse::<usize>() {
                Ok(i) => candidates.get(i),
                Err(_) => {
                    let lw = w.to_lowercase();
                    candidates
                        .iter()
                        .find(|c| c.info.name.to_lowercase().contains(&lw))
                }
            };
            let names: Vec<String> = candidates
                .iter()
                .map(|c| format!("{}: {}", c.info.index, c.info.name))
                .collect();
            found.ok_or_else(|| {
                GpuError::NoDevice(format!(
                    "no device matches '{w}' (have {})",
                    names.join("; ")
                ))
            })?
        }
        None => candidates
            .iter()
            .filter(|c| c.why_not.is_none())
            .min_by_key(|c| (c.rank, c.info.index))
            .ok_or_else(|| {
                let why: Vec<String> = candidates
                    .iter()
                    .map(|c| format!("{}: {}", c.info.name, c.why_not.as_deref().unwrap_or("")))
                    .collect();
                GpuError::NoDevice(why.join("; "))
            })?,
    };
    if let Some(why) = &pick.why_not {
        return Err(GpuError::NoDevice(format!("{}: {why}", pick.info.name)));
    }
    Ok(pick)
}
